"""What a bake is asked to do, checked before any work; needs no Blender (the batch runner uses it too)."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from ..core.fracture.fracture import MAX_RECURSION, FractureOptions
from ..core.fracture.planes import ShatterOptions, check_cut_settings
from ..cut.errors import CommandError
from . import file_safety, input_checks

INPUT_SUFFIXES = (".blend", ".glb", ".gltf", ".obj", ".fbx", ".stl", ".ply")
OUTPUT_SUFFIXES = (".blend", ".glb")
# Pieces per object. Every piece becomes an object with its own rigid body; past a
# few thousand, Blender's object and physics bookkeeping, not the cuts, takes the time.
MAX_PIECES = 4096
SEED_BITS = 31
PATTERNS = ("planes", "voronoi")
SOURCES = ("random", "verts", "particles", "pencil")


@dataclass(frozen=True)
class BakeOptions:
    """How each asset is shattered. The command line's flags map onto these one to one."""

    pieces: int = ShatterOptions.pieces
    seed: int = ShatterOptions.seed
    objects: tuple[str, ...] = ()  # empty: every mesh object
    jitter: float = ShatterOptions.jitter
    min_size: float = ShatterOptions.min_size
    passive: bool = False
    ground: bool = True  # a passive ground under the pieces of a .blend with physics (`bake.add_ground`)
    physics: bool = True
    pattern: str = FractureOptions.pattern.lower()
    source: str = FractureOptions.source.lower()
    recursion: int = FractureOptions.recursion
    margin: float = FractureOptions.margin
    glue: float = 0.0  # the breaking threshold; 0: no glue

    def __post_init__(self) -> None:
        self._check_fracture()
        if not 2 <= self.pieces <= MAX_PIECES:
            raise CommandError(f"--pieces must be between 2 and {MAX_PIECES}, got {self.pieces}")
        if self.seed < 0:
            raise CommandError(f"--seed must not be negative, got {self.seed}")
        try:
            check_cut_settings(self.jitter, self.min_size, names=("--jitter", "--min-size"))
        except ValueError as error:
            raise CommandError(str(error)) from None
        repeated = sorted({name for name in self.objects if self.objects.count(name) > 1})
        if repeated:
            raise CommandError(f"--object {repeated[0]!r} is given more than once")

    def _check_fracture(self) -> None:
        if self.pattern not in PATTERNS:
            raise CommandError(f"--pattern must be one of {', '.join(PATTERNS)}, got {self.pattern!r}")
        if self.source not in SOURCES:
            raise CommandError(f"--source must be one of {', '.join(SOURCES)}, got {self.source!r}")
        if not 0 <= self.recursion <= MAX_RECURSION:
            raise CommandError(f"--recursion must be between 0 and {MAX_RECURSION}, got {self.recursion}")
        for flag, value in (("--margin", self.margin), ("--glue", self.glue)):
            if not (math.isfinite(value) and value >= 0.0):
                raise CommandError(f"{flag} must be a non-negative number, got {value:g}")
        if self.glue > 0 and not self.physics:
            raise CommandError("--glue holds rigid bodies together: it cannot go with --no-physics")

    def fracture(self) -> FractureOptions:
        """The core's fracture options for these flags (world-space lengths)."""
        return FractureOptions(
            pattern=self.pattern.upper(), source=self.source.upper(), recursion=self.recursion, margin=self.margin
        )

    def fracture_flags(self) -> list[str]:
        """The fracture's flags, those that differ from the defaults."""
        flags = []
        default = BakeOptions.__dataclass_fields__
        for name in ("pattern", "source", "recursion", "margin", "glue"):
            value = getattr(self, name)
            if value != default[name].default:
                flags += [f"--{name}", value if isinstance(value, str) else repr(value)]
        return flags

    def flags(self) -> list[str]:
        """These options as command-line flags (for a worker process or a farm task)."""
        flags = [
            "--pieces",
            str(self.pieces),
            "--seed",
            str(self.seed),
            "--jitter",
            repr(self.jitter),
            "--min-size",
            repr(self.min_size),
        ]
        flags += [f"--object={name}" for name in self.objects]  # one word: a name may start with "-"
        if self.passive:
            flags.append("--passive")
        if not self.physics:
            flags.append("--no-physics")
        if not self.ground:
            flags.append("--no-ground")
        return flags + self.fracture_flags()


def asset_seed(name: str, seed: int) -> int:
    """The shatter seed of one asset, from its name (its path relative to a batch's folder, or its file name):
    the same wherever it is baked, different per name."""
    digest = hashlib.blake2b(f"{seed}\0{name}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") >> (64 - SEED_BITS)


def check_paths(input_path: Path, output_path: Path, inputs: Iterable[Path] = (), overwrite: bool = False) -> None:
    """Raise CommandError for an input or output that cannot work; reads and writes nothing.

    `inputs`: every input of the run, none of which the output may replace.
    """
    file_safety.check_name_lengths(input_path, "input")
    if not input_path.is_file():
        raise CommandError(f"input file not found: {input_path}")
    if input_path.suffix.lower() not in INPUT_SUFFIXES:
        raise CommandError(
            f"unknown input format {input_path.suffix or '(none)'!r}; use one of {', '.join(INPUT_SUFFIXES)}"
        )
    if output_path.suffix.lower() not in OUTPUT_SUFFIXES:
        raise CommandError(f"unknown output format {output_path.suffix or '(none)'!r}; use .blend or .glb")
    file_safety.check_output(output_path, [input_path, *inputs], overwrite)
    input_checks.check_input(input_path)
