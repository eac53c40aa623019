"""The command line: pre-fractured asset baking, and the demo.

    python -m blade_slice bake INPUT -o OUTPUT --pieces N --seed S
    python -m blade_slice demo [--output DIR]

Inside Blender the same code runs with
`blender --background --python-expr "import sys; from blade_slice.cli import main; sys.exit(main(['bake', ...]))"`
(with the repository on `sys.path`, or the installed extension's module path;
`sys.exit` passes the exit code on, `main` itself only returns it).
Errors end with a non-zero exit code and one line naming the problem.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import CommandError

EXIT_OK, EXIT_ERROR, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m blade_slice", description="Blade-mode slicing for Blender.")
    commands = parser.add_subparsers(dest="command", required=True)

    bake = commands.add_parser("bake", help="shatter the meshes of a file into pieces and save the result")
    bake.add_argument("input", type=Path, help="a .blend, .glb, .gltf, .obj, .fbx, .stl or .ply file")
    bake.add_argument("-o", "--output", type=Path, required=True, help="a .blend or .glb file to write")
    bake.add_argument("--pieces", type=int, default=8, help="pieces per object (default 8)")
    bake.add_argument("--seed", type=int, default=0, help="the same seed gives the same pieces (default 0)")
    bake.add_argument("--object", action="append", dest="objects", metavar="NAME",
                      help="shatter only this object (repeat for more); default: every mesh object")
    bake.add_argument("--jitter", type=float, default=0.3, help="how far cuts stray from the centre, 0..1")
    bake.add_argument("--min-size", type=float, default=0.0, help="pieces smaller than this are not cut again")
    bake.add_argument("--passive", action="store_true", help="pieces rest until something hits them")
    bake.add_argument("--no-physics", action="store_true", help="no rigid bodies on the pieces")
    bake.add_argument("--quiet", action="store_true", help="no progress bar")

    demo = commands.add_parser("demo", help="build a scene, cut it in blade mode, simulate, render, save")
    demo.add_argument("--output", type=Path, default=Path("demo_output"), help="folder for the .blend and PNGs")
    demo.add_argument("--frames", type=int, default=72, help="frames to simulate (default 72)")
    return parser


def _ensure_registered() -> bool:
    """Register the add-on unless Blender already has it enabled (an installed extension); True if it did."""
    import bpy
    from . import register

    if hasattr(bpy.types, "BLADE_OT_slice"):
        return False
    register()
    return True


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return EXIT_USAGE if exit_.code else EXIT_OK  # argparse printed the usage or the help
    try:
        import bpy  # noqa: F401  (the commands need Blender; say so plainly when it is missing)
    except ImportError:
        print(f"{parser.prog} {args.command}: error: needs Blender's bpy module "
              "(run it with the bpy wheel installed, e.g. python3.11 dev.py demo)", file=sys.stderr)
        return EXIT_ERROR
    registered = _ensure_registered()
    try:
        if args.command == "bake":
            from .bake import bake
            bake(args.input, args.output, pieces=args.pieces, seed=args.seed, objects=args.objects,
                 jitter=args.jitter, min_size=args.min_size, passive=args.passive,
                 physics=not args.no_physics, progress=not args.quiet)
        else:
            from .demo import run_demo
            run_demo(args.output, frames=args.frames)
    except CommandError as error:
        print(f"{parser.prog} {args.command}: error: {error}", file=sys.stderr)
        return EXIT_ERROR
    finally:
        if registered:  # leave the process as found: bpy 4.2 crashes on exit with operators still registered
            from . import unregister
            unregister()
    return EXIT_OK
