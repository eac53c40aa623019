"""Where a cut spends its time: stage by stage, then, with --cprofile, cProfile's view.

Stages are timed by wrapping the pipeline's functions where `cut.slicing`,
`cut.pipeline`, `cut.fragments` and `physics.handoff` look them up; a stage's time includes
the stages inside it (write_mesh is inside build_objects). Medians over the
runs, in ms. With --against REVISION the package as it was then cuts the same
meshes by `slice_object`, in turns with today's `bpy.ops.blade.slice`: one column each.

Run: python benchmarks/profile_slice.py [WORD ...] [--against REVISION] [--no-physics] [--cprofile] [--rounds N]
(needs the bpy module; WORDs pick the meshes, "stroke" the stroke)
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import cProfile
import functools
import importlib
import pathlib
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from types import ModuleType

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from benchmarks import slice_scenes  # noqa: E402
from blade_slice.cut import fragments  # noqa: E402

# (module in the package, attribute, stage name): each is timed where the pipeline looks it up. An attribute may
# be a class's method ("Class.method"), and "a|b" names what the stage was called in older revisions.
STAGES = (
    ("cut.pipeline", "read_mesh_to_cut", "read"),
    ("cut.slicing", "slice_mesh", "core cut"),
    ("cut.pipeline", "split_into_parts", "parts"),
    ("cut.pipeline", "build_fragments", "build objects"),
    ("cut.pipeline", "volumes_and_centers", "  volume and centre"),
    ("cut.pipeline", "_recentered", "  recentre"),
    ("cut.pipeline", "solid_volume", "  volume"),
    ("mesh.mesh_io", "write_mesh", "  write mesh"),
    ("cut.fragments", "FragmentMaker.make|create_fragment", "  create object"),
    ("cut.pipeline", "ready_for_physics", "physics: ready"),
    ("cut.pipeline", "piece_bodies", "physics: bodies"),
    ("physics.handoff", "launch_pieces", "physics: launch"),
    ("cut.fragments", "adopt_children", "adopt children"),
    ("cut.fragments", "retire_source", "retire source"),
)
TOTAL = "whole cut"


@contextlib.contextmanager
def timed_stages(package: ModuleType, totals: dict):
    found = [_where(package, module, names) for module, names, _ in STAGES]

    def wrap(fn, stage):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                totals[stage] += time.perf_counter() - start

        return timed

    originals = [getattr(owner, name) if owner is not None else None for owner, name in found]
    for (owner, name), fn, (_, _, stage) in zip(found, originals, STAGES):
        if owner is not None:
            setattr(owner, name, wrap(fn, stage))
    try:
        yield
    finally:
        for (owner, name), fn in zip(found, originals):
            if owner is not None:
                setattr(owner, name, fn)


def _where(package: ModuleType, module: str, names: str) -> tuple[object | None, str]:
    """The object that holds the first of `names` ("a|b") the package has, and its attribute name."""
    for path in names.split("|"):
        owner: object = importlib.import_module(f"{package.__name__}.{module}")
        *outer, name = path.split(".")
        for part in outer:
            owner = getattr(owner, part, None)
        if owner is not None and hasattr(owner, name):
            return owner, name
    return None, names


def breakdowns(cuts: dict[str, tuple[ModuleType, Callable[[], float]]], repeat: int) -> dict[str, dict[str, float]]:
    """For each of `cuts` (column name: its package, and a cut giving its own seconds), the median ms of each
    stage and of the whole cut over `repeat` runs, the cuts taken in turns."""
    runs: dict[str, list[dict]] = {column: [] for column in cuts}
    for _, cut in cuts.values():
        cut()  # warm
    for _ in range(repeat):
        for column, (package, cut) in cuts.items():
            totals: dict[str, float] = collections.defaultdict(float)
            with timed_stages(package, totals):
                totals[TOTAL] = cut()
            runs[column].append(totals)
    names = [TOTAL, *(stage for *_, stage in STAGES)]
    return {
        column: {name: statistics.median(run.get(name, 0.0) for run in column_runs) * 1e3 for name in names}
        for column, column_runs in runs.items()
    }


def print_breakdowns(label: str, columns: dict[str, dict[str, float]]) -> None:
    print(f"{label}\n  | stage | {' | '.join(f'{column} (ms)' for column in columns)} |")
    print(f"  |---|{'---|' * len(columns)}")
    for name in columns[next(iter(columns))]:
        values = [breakdown[name] for breakdown in columns.values()]
        if max(values) > 0.05:
            print(f"  | {name.strip() if name == name.lstrip() else '- ' + name.strip()} | ", end="")
            print(
                " | ".join(
                    f"{value:.1f} ({value / breakdown[TOTAL]:.0%})"
                    for value, breakdown in zip(values, columns.values())
                )
                + " |"
            )
    for column, breakdown in columns.items():
        outer = sum(ms for name, ms in breakdown.items() if name != TOTAL and not name.startswith(" "))
        print(f"  ({column}: {breakdown[TOTAL] - outer:.1f} ms outside the stages)")


def print_cprofile(cut: Callable[[], float], lines: int = 25) -> None:
    profile = cProfile.Profile()
    profile.enable()
    for _ in range(3):
        cut()
    profile.disable()
    stats = pstats.Stats(profile)
    for order in ("cumulative", "tottime"):
        print(f"  cProfile, 3 cuts, by {order}:")
        stats.sort_stats(order).print_stats(lines)


def main() -> None:
    arguments = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    arguments.add_argument("--against", metavar="REVISION", help="also cut with the package as it was at REVISION")
    arguments.add_argument("words", nargs="*", help="only the meshes (or the stroke) named by one of these words")
    arguments.add_argument("--no-physics", action="store_true", help="only the cuts without rigid bodies")
    arguments.add_argument("--cprofile", action="store_true", help="print cProfile's view of today's cuts")
    arguments.add_argument("--rounds", type=int, help="cuts of each mesh (default 9, 5 above 50k faces)")
    args = arguments.parse_args()
    base = slice_scenes.fresh_session(args.against)
    try:
        for label, make in slice_scenes.MESHES.items():
            if args.words and not any(word in label for word in args.words):
                continue
            source = make()
            for physics in (False,) if args.no_physics else (False, True):
                repeat = args.rounds or (5 if len(source.data.polygons) > 50_000 else 9)
                cut = functools.partial(slice_scenes.time_blade_slice, source, physics)
                cuts = {"now": (blade_slice, cut)}
                if base is not None:
                    then = functools.partial(slice_scenes.time_slice_object, base.slice_object, source, physics)
                    cuts = {args.against: (base, then), **cuts}
                rigid = "with" if physics else "no"
                print_breakdowns(
                    f"{label}, {len(source.data.polygons):,} tris, {rigid} rigid bodies", breakdowns(cuts, repeat)
                )
                if args.cprofile:
                    print_cprofile(cut)
            fragments.remove_object(source)
        if args.words and "stroke" not in args.words:
            return
        stroke = slice_scenes.TimedStroke(slice_scenes.props_in_a_row())
        strokes = {"now": (blade_slice, stroke)}
        if base is not None:
            strokes = {args.against: (base, slice_scenes.TimedStroke(stroke.props, base)), **strokes}
        label = f"a stroke over {len(stroke.props)} props of 1,344 faces (2,560 triangles), no physics"
        print_breakdowns(label, breakdowns(strokes, args.rounds or 9))
        if args.cprofile:
            print_cprofile(stroke)
    finally:
        blade_slice.unregister()


if __name__ == "__main__":
    main()
