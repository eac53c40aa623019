"""A whole fracture: the pattern (repeated planes or Voronoi cells), then recursion, then which pieces touch.

    steps = fracture_steps(mesh, ShatterOptions(pieces=24), FractureOptions(pattern="VORONOI"))
    for done, total in steps: ...            # a modal operator steps it; dropping it cancels
    result = <the generator's return value>  # FractureResult: pieces, contacts

Recursion splits pieces again into Voronoi cells of random points inside them,
level by level: at each level the pieces are taken in the chosen order, each
is split with `recursion_chance`, at most `recursion_limit` of them (0: no
limit), and none smaller than the minimum size.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from ..mesh.mass import volume_and_center
from ..mesh.mesh_data import MeshData
from ..mesh.parts import split_parts
from . import points as point_sources
from .contacts import contacts, without_bookkeeping
from .planes import (
    CAP_EDGE_FLAG,
    CAP_FACE_FLAG,
    PLANE_TAG,
    Piece,
    ShatterOptions,
    ShatterResult,
    check_cut_settings,
    diagonal,
    shatter_steps,
)
from .voronoi import flagged, voronoi_steps

PATTERNS = ("PLANES", "VORONOI")
SOURCES = ("RANDOM", "VERTS", "PARTICLES", "PENCIL", "CURSOR")
RECURSION_ORDERS = ("RANDOM", "SMALL", "BIG", "CURSOR")
MAX_RECURSION = 8
CONTACT_TOLERANCE = 1e-6  # of the whole's size: caps this close count as touching

_Result = TypeVar("_Result")
Steps = Generator[tuple[int, int], None, _Result]  # yields (done, total), returns its result


@dataclass(frozen=True)
class FractureOptions:
    """What a fracture adds to a shatter's `ShatterOptions`, and the one home of these defaults (the operator,
    the bake). Lengths are in the mesh's units here; the Blender side converts from world space.

    - `pattern`: "PLANES" (repeated cuts, `planes.py`) or "VORONOI" (cells of seed points).
    - `source`: where Voronoi seeds come from; "VERTS" uses the mesh's vertices, "PARTICLES" and "PENCIL"
      points the caller reads, "CURSOR" points concentrated about `cursor` (spread `cursor_radius`).
    - `noise`: each seed moved by up to this fraction of the mesh's size.
    - `margin`: the gap between neighbouring cells (each shrinks by margin / 2).
    - `recursion` levels, `recursion_chance` per piece, `recursion_order`, `recursion_limit` (0: all),
      `recursion_pieces`: cells per piece split again.
    """

    pattern: str = "PLANES"
    source: str = "RANDOM"
    noise: float = 0.0
    margin: float = 0.0
    recursion: int = 0
    recursion_chance: float = 1.0
    recursion_order: str = "RANDOM"
    recursion_limit: int = 0
    recursion_pieces: int = 4
    cursor: tuple[float, ...] | None = None
    cursor_radius: float = 0.25

    def check(self) -> None:
        """Raise ValueError naming the first option out of range."""
        for name, choice, allowed in (
            ("pattern", self.pattern, PATTERNS),
            ("source", self.source, SOURCES),
            ("recursion_order", self.recursion_order, RECURSION_ORDERS),
        ):
            if choice not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, got {choice!r}")
        for name, value in (("noise", self.noise), ("margin", self.margin), ("cursor_radius", self.cursor_radius)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value!r}")
        if not 0 <= self.recursion <= MAX_RECURSION:
            raise ValueError(f"recursion must be between 0 and {MAX_RECURSION} levels, got {self.recursion}")
        if not 0.0 <= self.recursion_chance <= 1.0:
            raise ValueError(f"recursion_chance must be between 0 and 1, got {self.recursion_chance:g}")
        if self.recursion_limit < 0:
            raise ValueError(f"recursion_limit must not be negative, got {self.recursion_limit}")
        if self.recursion_pieces < 2:
            raise ValueError(f"recursion_pieces must be at least 2, got {self.recursion_pieces}")
        needs_cursor = self.source == "CURSOR" or (self.recursion and self.recursion_order == "CURSOR")
        if needs_cursor and self.cursor is None:
            raise ValueError("points near the cursor need the cursor's position")


@dataclass
class FractureResult:
    pieces: list[Piece]
    contacts: list[tuple[int, int]] = field(default_factory=list)  # indices of pieces whose caps touch
    seeds: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # the Voronoi seeds used (top level)
    cut_seconds: list[float] = field(default_factory=list)  # per cut (planes) or per cell (Voronoi)


def fracture_steps(
    mesh: MeshData,
    settings: ShatterOptions,
    fracture: FractureOptions = FractureOptions(),
    *,
    source_points: ArrayLike | None = None,
    separate_parts: bool = True,
    **slice_options: Any,
) -> Generator[tuple[int, int], None, FractureResult]:
    """The fracture one step at a time: yields (steps done, steps planned so far), returns a FractureResult.

    `source_points`: the seeds to draw from for "PARTICLES" and "PENCIL" (mesh space). `settings.pieces`
    is the number of cells for Voronoi (met exactly when the source has that many distinct points inside
    the mesh; a cell of a concave mesh that falls apart gives a piece per part with `separate_parts`), the
    target for planes. Everything is checked here, before the first step (ValueError).
    """
    fracture.check()
    check_cut_settings(settings.jitter, settings.min_size)
    if settings.pieces < 1:
        raise ValueError(f"pieces must be at least 1, got {settings.pieces}")
    mesh.validate()
    rng = np.random.default_rng(settings.seed)
    start = flagged(mesh)
    seeds = np.zeros((0, 3))
    first: Generator[tuple[int, int], None, ShatterResult]
    if fracture.pattern == "VORONOI":
        seeds = voronoi_seeds(start, settings.pieces, fracture, rng, source_points)
        first = voronoi_steps(start, seeds, margin=fracture.margin, separate_parts=False, **slice_options)
    else:
        first = shatter_steps(
            start,
            settings.pieces,
            seed=settings.seed,
            jitter=settings.jitter,
            min_size=settings.min_size,
            view_direction=settings.view_direction,
            **slice_options,
        )
    return _steps(first, seeds, settings, fracture, rng, separate_parts, slice_options)


def voronoi_seeds(
    mesh: MeshData,
    count: int,
    fracture: FractureOptions,
    rng: np.random.Generator,
    source_points: ArrayLike | None = None,
) -> np.ndarray:
    """`count` distinct seeds from the chosen source, with noise (fewer when the source has fewer)."""
    size = float(np.linalg.norm(np.ptp(mesh.positions, axis=0)))
    if fracture.source == "RANDOM":
        candidates = point_sources.random_in_volume(mesh, count, rng)
    elif fracture.source == "CURSOR":
        assert fracture.cursor is not None, "FractureOptions.check() requires it"
        radius = fracture.cursor_radius if fracture.cursor_radius > 0 else 0.25 * size
        candidates = point_sources.near_point(mesh, fracture.cursor, count, radius, rng)
    elif fracture.source == "VERTS":
        candidates = mesh.positions
    else:
        candidates = np.zeros((0, 3)) if source_points is None else np.asarray(source_points, np.float64)
        if not len(candidates):
            what = "particles" if fracture.source == "PARTICLES" else "grease pencil or annotation points"
            raise ValueError(f"the point source has no {what}")
    candidates = point_sources.with_noise(candidates, fracture.noise, size, rng)
    return point_sources.pick(candidates, count, rng, spacing=1e-9 * size)


def _steps(
    first: Steps[ShatterResult],
    seeds: np.ndarray,
    settings: ShatterOptions,
    fracture: FractureOptions,
    rng: np.random.Generator,
    separate: bool,
    slice_options: dict[str, Any],
) -> Steps[FractureResult]:
    result = yield from first
    pieces = [piece for piece in result.pieces if piece.mesh.num_faces]
    seconds = list(result.cut_seconds)
    done = len(seconds)
    next_id = 1 + max((_top_tag(p.mesh) for p in pieces), default=-1)
    for _level in range(fracture.recursion):
        chosen = set(_chosen(pieces, settings.min_size, fracture, rng))
        split: list[Piece] = []
        for index, piece in enumerate(pieces):
            if index not in chosen:
                split.append(piece)
                continue
            inner = point_sources.random_in_volume(piece.mesh, fracture.recursion_pieces, rng)
            total = done + len(inner) * (len(chosen) - len(split) + len(pieces) - index)
            cells = yield from _forwarded(
                voronoi_steps(
                    _reflagged(piece),
                    inner,
                    margin=fracture.margin,
                    separate_parts=False,
                    plane_ids=next_id,
                    **slice_options,
                ),
                done,
                total,
            )
            next_id += len(inner) ** 2
            done += len(inner)
            seconds.extend(cells.cut_seconds)
            split.extend(cell for cell in cells.pieces if cell.mesh.num_faces)
        pieces = split
    if separate:
        pieces = [part for piece in pieces for part in _parts(piece)]
    meshes = [piece.mesh for piece in pieces]
    touching = contacts(meshes, gap=fracture.margin * 1.001 + CONTACT_TOLERANCE * _size(meshes))
    final = [Piece(without_bookkeeping(p.mesh), p.cap_faces, p.cap_edges, p.volume, p.center) for p in pieces]
    return FractureResult(final, touching, seeds, seconds)


def _forwarded(steps: Steps[_Result], done: int, total: int) -> Steps[_Result]:
    """Step through `steps`, yielding (done + k, total) after its k-th step; returns its result."""
    k = 0
    while True:
        try:
            next(steps)
        except StopIteration as finished:
            return finished.value
        k += 1
        yield done + k, max(total, done + k)


def _chosen(pieces: list[Piece], min_size: float, fracture: FractureOptions, rng: np.random.Generator) -> list[int]:
    """The pieces one recursion level splits: taken in the chosen order, each with the chance, up to the limit."""
    if fracture.recursion_order == "RANDOM":
        order = rng.permutation(len(pieces))
    else:
        if fracture.recursion_order == "CURSOR":
            cursor = np.asarray(fracture.cursor, dtype=np.float64)
            key = np.array([np.linalg.norm(p.center - cursor) for p in pieces])
        else:
            key = np.array([abs(p.volume) for p in pieces])
            if fracture.recursion_order == "BIG":
                key = -key
        order = np.argsort(key, kind="stable")
    draws = rng.random(len(pieces))
    chosen: list[int] = []
    for index in order.tolist():
        if fracture.recursion_limit and len(chosen) >= fracture.recursion_limit:
            break
        if draws[index] < fracture.recursion_chance and diagonal(pieces[index].mesh) >= min_size:
            chosen.append(index)
    return chosen


def _reflagged(piece: Piece) -> MeshData:
    """The piece's mesh with its caps flagged again (the planes pattern hands pieces over without the flags)."""
    mesh = flagged(piece.mesh)
    mesh.attributes[CAP_FACE_FLAG] = mesh.attributes[CAP_FACE_FLAG].with_data(_mask(mesh.num_faces, piece.cap_faces))
    mesh.attributes[CAP_EDGE_FLAG] = mesh.attributes[CAP_EDGE_FLAG].with_data(_mask(mesh.num_edges, piece.cap_edges))
    return mesh


def _parts(piece: Piece) -> list[Piece]:
    parts = split_parts(piece.mesh, piece.cap_faces, piece.cap_edges)
    if len(parts) == 1:
        return [piece]
    return [Piece(part.mesh, part.cap_faces, part.cap_edges, *volume_and_center(part.mesh)) for part in parts]


def _mask(count: int, indices: np.ndarray) -> np.ndarray:
    mask = np.zeros(count, dtype=bool)
    mask[indices] = True
    return mask


def _top_tag(mesh: MeshData) -> int:
    tags = mesh.attributes.get(PLANE_TAG)
    return int(tags.data.max(initial=-1)) if tags is not None else -1


def _size(meshes: list[MeshData]) -> float:
    if not meshes:
        return 0.0
    positions = np.concatenate([m.positions for m in meshes])
    return float(np.linalg.norm(np.ptp(positions, axis=0))) if len(positions) else 0.0
