"""The command line: pre-fractured asset baking.

    blender -b -c blade_slice bake INPUT -o OUTPUT --pieces N --seed S    (the installed extension)
    python -m blade_slice bake INPUT -o OUTPUT --pieces N --seed S        (a clone, with the bpy module)
    python -m blade_slice bake FOLDER... -o OUTPUT_FOLDER --jobs 2 --report report.json

Both ways run `main`; it returns the exit code: 0, 1 for a problem the user can
fix (one line on stderr naming it), 2 for a malformed command line, 128 + the
signal's number when interrupted (130 for Ctrl-C; nothing half-made is left).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import sys
from collections.abc import Iterator
from pathlib import Path

from ..core.fracture.fracture import MAX_RECURSION, FractureOptions
from ..core.fracture.planes import ShatterOptions
from ..cut.errors import CommandError
from . import batch, file_safety, interrupts, stages
from .bake_options import INPUT_SUFFIXES, MAX_PIECES, PATTERNS, SOURCES, BakeOptions

EXIT_OK, EXIT_ERROR, EXIT_USAGE = 0, 1, 2
PROG = "python -m blade_slice"


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description="Blade-mode slicing for Blender.")
    commands = parser.add_subparsers(dest="command", required=True)

    bake = commands.add_parser(
        "bake",
        help="shatter the meshes of files into pieces and save the results",
        description="One INPUT file: OUTPUT is the file to write. Several inputs or a folder: OUTPUT is a "
        "folder, and each asset is baked in its own worker process.",
    )
    bake.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help=f"a file to bake ({', '.join(INPUT_SUFFIXES)}), or a folder of them; several make a batch",
    )
    bake.add_argument(
        "-o",
        "--output",
        required=True,
        help="the .blend or .glb file to write (one INPUT file), or the folder to write into (a batch); required",
    )
    bake.add_argument(
        "--pieces",
        type=int,
        default=ShatterOptions.pieces,
        help=f"how many pieces to cut each object into, 2..{MAX_PIECES} (default {ShatterOptions.pieces}): "
        "for voronoi exactly this many cells when the source has enough points (a cell of a concave mesh that "
        "falls apart gives a piece per part); for planes a target, the number of cuts plus one, and a piece that "
        "falls apart gives more",
    )
    bake.add_argument(
        "--seed",
        type=int,
        default=ShatterOptions.seed,
        help="a whole number >= 0; the same seed gives the same pieces; each asset's own seed comes from it and "
        f"its --seed-name (default {ShatterOptions.seed})",
    )
    bake.add_argument(
        "--seed-name",
        metavar="NAME",
        help="the name an asset's seed comes from, with --seed (default: the input's file name; a batch passes "
        "each asset's path relative to the folder given, so that equal names in two folders differ)",
    )
    bake.add_argument(
        "--object",
        action="append",
        dest="objects",
        metavar="NAME",
        help="shatter only the object of this name (repeat for more; --object=NAME for a name starting with -); "
        "default: every mesh object in the scene",
    )
    bake.add_argument(
        "--jitter",
        type=float,
        default=ShatterOptions.jitter,
        help="how far each cut strays from the piece's centre, as a fraction 0..1 of its half-extent "
        f"(default {ShatterOptions.jitter})",
    )
    bake.add_argument(
        "--min-size",
        type=float,
        default=ShatterOptions.min_size,
        help="pieces whose bounding-box diagonal is smaller than this, in world units (metres), are not cut again "
        f"(default {ShatterOptions.min_size:g}: no limit)",
    )
    bake.add_argument(
        "--passive", action="store_true", help="the pieces' rigid bodies rest until something hits them (default: off)"
    )
    bake.add_argument(
        "--no-physics", action="store_true", help="give the pieces no rigid bodies (default: active rigid bodies)"
    )
    bake.add_argument(
        "--no-ground",
        action="store_true",
        help="leave out the passive ground a baked .blend with physics gets under its pieces, in its own "
        "collection, so that pressing play shows them fall and rest (default: the ground is added)",
    )
    bake.add_argument(
        "--overwrite", action="store_true", help="replace outputs that exist (default: an existing output is kept)"
    )
    fracture = bake.add_argument_group("fracture")
    fracture.add_argument(
        "--pattern",
        choices=PATTERNS,
        default=FractureOptions.pattern.lower(),
        help="planes: repeated cuts through each piece's centre; voronoi: cells around points (default planes)",
    )
    fracture.add_argument(
        "--source",
        choices=SOURCES,
        default=FractureOptions.source.lower(),
        help="where voronoi points come from: random in the volume, the mesh's own vertices, its particle "
        "systems, or the file's grease pencil and annotation strokes (default random)",
    )
    fracture.add_argument(
        "--recursion",
        type=int,
        default=FractureOptions.recursion,
        help=f"break every piece again into {FractureOptions.recursion_pieces} voronoi cells, this many times, "
        f"0..{MAX_RECURSION} (default 0)",
    )
    fracture.add_argument(
        "--margin",
        type=float,
        default=FractureOptions.margin,
        help="a gap between voronoi cells, in metres (default 0)",
    )
    fracture.add_argument(
        "--glue",
        type=float,
        default=0.0,
        metavar="THRESHOLD",
        help="hold touching pieces together with Fixed rigid body constraints that break at this impulse "
        "(default 0: no glue)",
    )
    bake.add_argument(
        "--resume",
        action="store_true",
        help="keep outputs newer than their input; bake the others, replacing stale ones (default: off)",
    )
    bake.add_argument(
        "--report", type=Path, metavar="FILE", help="write a JSON report of every asset to FILE (default: none)"
    )
    bake.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bar or per-asset lines; the summary, notes and errors stay (default: off)",
    )
    batch_options = bake.add_argument_group("folders and batches")
    batch_options.add_argument(
        "--recursive",
        action="store_true",
        help="look for assets in subfolders too, through symlinked folders (default: the folder's own files)",
    )
    batch_options.add_argument(
        "--glob", metavar="PATTERN", help="only files matching this pattern, e.g. '*.glb' (default: every input format)"
    )
    batch_options.add_argument("--format", choices=("blend", "glb"), help="the format a batch writes (default blend)")
    batch_options.add_argument(
        "--jobs",
        type=int,
        default=batch.default_jobs(),
        help=f"assets baked at once, one worker process each (default: the CPU count, {batch.default_jobs()} here)",
    )
    batch_options.add_argument(
        "--list-commands",
        action="store_true",
        help="print the command that bakes each asset on its own (for a farm), one a line, and stop (default: off)",
    )
    return parser


def main(argv: list[str] | None = None, prog: str = PROG) -> int:
    with interrupts.recorded():
        return interrupts.final_exit_code(_main(argv, prog), interrupted_line(prog))


def interrupted_line(prog: str = PROG) -> str:
    return f"{prog} bake: interrupted; nothing half-written was left"


def _main(argv: list[str] | None, prog: str) -> int:
    parser = build_parser(prog)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return EXIT_USAGE if exit_.code else EXIT_OK  # argparse printed the usage or the help
    stages.reached("parsed")
    command = f"{prog} {args.command}"
    if importlib.util.find_spec("bpy") is None:
        print(
            f"{command}: error: needs Blender's bpy module "
            "(run it with the bpy wheel installed, e.g. .venvs/bpy-5.0/bin/python, made by python3.11 dev.py build)",
            file=sys.stderr,
        )
        return EXIT_ERROR
    try:
        interrupts.checkpoint()
        return _bake(args, command)
    except KeyboardInterrupt as interrupt:
        print(interrupted_line(prog), file=sys.stderr)
        return interrupts.exit_code(interrupt)
    except CommandError as error:
        message = str(error)
    except OSError as error:  # what no check foresaw (a full disk, a file vanishing): one line still
        message = f"{error.strerror or error}" + (f": {error.filename}" if error.filename else "")
    if interrupts.received() is not None:  # the interrupt ended the work, as an error: it is the interrupt
        return EXIT_ERROR  # main's final_exit_code turns this into the interrupt's code and line
    print(f"{command}: error: {message}", file=sys.stderr)
    return EXIT_ERROR


def _paths(values: list[str], what: str) -> list[Path]:
    """The command line's paths; a blank one is refused (Path("") would be the current folder)."""
    blank = [value for value in values if not value.strip()]
    if blank:
        raise CommandError(f"{what} {blank[0]!r} is blank; name a file or a folder")
    return [Path(value) for value in values]


def _bake(args: argparse.Namespace, command: str) -> int:
    inputs = _paths(args.inputs, "INPUT")
    (output,) = _paths([args.output], "-o")
    for path in inputs:
        file_safety.check_name_lengths(path, "input")
    file_safety.check_name_lengths(output, "output")
    if args.seed_name is not None and batch.is_batch(inputs):
        raise CommandError("--seed-name is for one input; a batch names each asset by its path in the folder")
    options = BakeOptions(
        pieces=args.pieces,
        seed=args.seed,
        objects=tuple(args.objects or ()),
        jitter=args.jitter,
        min_size=args.min_size,
        passive=args.passive,
        ground=not args.no_ground,
        physics=not args.no_physics,
        pattern=args.pattern,
        source=args.source,
        recursion=args.recursion,
        margin=args.margin,
        glue=args.glue,
    )
    if args.jobs < 1:
        raise CommandError(f"--jobs must be at least 1, got {args.jobs}")
    notes: list[str] = []
    assets = batch.plan(
        inputs,
        output,
        suffix=args.format and f".{args.format}",
        recursive=args.recursive,
        glob=args.glob,
        overwrite=args.overwrite,
        resume=args.resume,
        notes=notes,
    )
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    if args.report is not None:
        file_safety.check_output(args.report, [*(a.input for a in assets), *(a.output for a in assets)], overwrite=True)
    if args.list_commands:
        passed_on = [flag for flag, given in (("--overwrite", args.overwrite), ("--resume", args.resume)) if given]
        for line in batch.list_commands(assets, options, passed_on):
            print(line)
        for asset in assets:
            if asset.status == batch.FAILED:
                print(f"{command}: error: {asset.error}", file=sys.stderr)
        return EXIT_ERROR if any(a.status == batch.FAILED for a in assets) else EXIT_OK
    if batch.is_batch(inputs):
        jobs = min(args.jobs, max(1, sum(not a.status for a in assets)))
        seconds = batch.run(assets, options, jobs, progress=not args.quiet)
        print(batch.summary(assets, seconds, jobs), file=sys.stderr)
    else:
        assets[0].seed_name = args.seed_name or assets[0].input.name
        seconds = _bake_here(assets[0], options, progress=not args.quiet)
        jobs = 1
    if args.report is not None:
        stages.reached("batch-report")
        interrupts.checkpoint()
        batch.write_report(args.report, assets, seconds, jobs)
    failed = [a for a in assets if a.status == batch.FAILED]
    if failed and not batch.is_batch(inputs):
        raise CommandError(failed[0].error)
    return EXIT_ERROR if failed else EXIT_OK


def _bake_here(asset: batch.Asset, options: BakeOptions, progress: bool) -> float:
    """Bake one asset in this process (what each worker and farm task does); fills in `asset`."""
    if asset.status:  # up to date, or refused
        if asset.status == batch.UP_TO_DATE:
            print(f"{asset.output} is up to date", file=sys.stderr)
        return 0.0
    stages.reached("starting-blender")
    import bpy  # noqa: F401  (first: the bpy module is what makes bmesh importable)

    from .bake import bake

    try:
        with addon_registered():
            stages.reached("blender-started")
            result = bake(
                asset.input,
                asset.output,
                options,
                overwrite=asset.replace,
                progress=progress,
                seed_name=asset.seed_name,
            )
    except CommandError as error:
        asset.status, asset.error = batch.FAILED, str(error)
        return 0.0
    interrupts.checkpoint()  # a signal during the rename: say so, not that it worked
    asset.status, asset.result, asset.seconds = batch.BAKED, result.to_json(), result.bake_seconds
    for line in result.skipped + result.disarmed + result.notes:
        print(f"note: {line}", file=sys.stderr)
    counts = ", ".join(f"{name} {count}" for name, count in result.object_pieces.items())
    print(  # the summary: --quiet keeps it, and the errors
        f"{result.pieces} pieces from {result.objects} object(s) ({counts}) in {result.bake_seconds:.2f} s "
        f"-> {asset.output}",
        file=sys.stderr,
    )
    return result.bake_seconds


@contextlib.contextmanager
def addon_registered() -> Iterator[None]:
    """The add-on registered within, unless Blender already has it enabled (an installed extension)."""
    import bpy

    from .. import register, unregister

    if hasattr(bpy.types, "BLADE_OT_slice"):
        yield
        return
    register()
    try:
        yield
    finally:
        unregister()  # leave the process as found: bpy 4.2 crashes on exit with operators still registered
