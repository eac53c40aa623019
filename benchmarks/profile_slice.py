"""Where `bpy.ops.blade.slice` spends its time: stage by stage, then cProfile's view.

Stages are timed by wrapping the pipeline's functions where `cut.slicing` and
`cut.fragments` call them; a stage's time includes the stages inside it
(write_mesh is inside build_fragments). Medians over the runs, in ms.

Run: python benchmarks/profile_slice.py [--cprofile]   (needs the bpy module)
"""

from __future__ import annotations

import collections
import contextlib
import cProfile
import functools
import pathlib
import pstats
import statistics
import sys
import time
from collections.abc import Callable

import bpy  # isort: skip  (first: the bmesh module exists only once bpy is loaded)

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from benchmarks import slice_scenes  # noqa: E402
from blade_slice.cut import fragments, slicing  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402
from blade_slice.physics import handoff  # noqa: E402

# (module, attribute, stage name): each is timed where the pipeline looks it up.
STAGES = (
    (slicing, "read_mesh_to_cut", "read"),
    (slicing, "slice_mesh", "core cut"),
    (slicing, "split_into_parts", "parts"),
    (slicing, "build_fragments", "build objects"),
    (slicing, "_recentered", "  recentre"),
    (slicing, "solid_volume", "  volume"),
    (mesh_io, "write_mesh", "  write mesh"),
    (fragments, "create_fragment", "  create object"),
    (slicing, "ready_for_physics", "physics: ready"),
    (slicing, "piece_bodies", "physics: bodies"),
    (handoff, "launch_pieces", "physics: launch"),
    (fragments, "adopt_children", "adopt children"),
    (fragments, "retire_source", "retire source"),
)


@contextlib.contextmanager
def timed_stages(totals: dict):
    originals = [(module, name, getattr(module, name)) for module, name, _ in STAGES]

    def wrap(fn, stage):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                totals[stage] += time.perf_counter() - start

        return timed

    for (module, name, stage), (_, _, fn) in zip(STAGES, originals):
        setattr(module, name, wrap(fn, stage))
    try:
        yield
    finally:
        for module, name, fn in originals:
            setattr(module, name, fn)


def stage_breakdown(cut: Callable[[], float], repeat: int) -> dict[str, float]:
    """Median ms per stage, and the whole `cut`'s (which gives its own seconds), over `repeat` runs."""
    runs = []
    cut()  # warm
    for _ in range(repeat):
        totals: dict[str, float] = collections.defaultdict(float)
        with timed_stages(totals):
            totals["operator"] = cut()
        runs.append(totals)
    names = ["operator", *(stage for *_, stage in STAGES)]
    return {name: statistics.median(run.get(name, 0.0) for run in runs) * 1e3 for name in names}


def print_breakdown(label: str, breakdown: dict[str, float]) -> None:
    total = breakdown["operator"]
    print(f"{label}: blade.slice {total:.1f} ms")
    for name, ms in breakdown.items():
        if name != "operator" and ms > 0.05:
            print(f"    {name:<18} {ms:7.1f} ms  {ms / total:5.1%}")
    outer = sum(ms for name, ms in breakdown.items() if name != "operator" and not name.startswith(" "))
    print(f"    {'(operator, rest)':<18} {total - outer:7.1f} ms  {(total - outer) / total:5.1%}")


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
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blade_slice.register()
    try:
        for label, make in slice_scenes.MESHES.items():
            source = make()
            for physics in (False, True):
                repeat = 5 if len(source.data.polygons) > 50_000 else 9
                name = f"{label}, {len(source.data.polygons):,} tris, {'with' if physics else 'no'} rigid bodies"
                cut = functools.partial(slice_scenes.time_blade_slice, source, physics)
                print_breakdown(name, stage_breakdown(cut, repeat))
                if "--cprofile" in sys.argv:
                    print_cprofile(cut)
            fragments.remove_object(source)
        stroke = slice_scenes.TimedStroke(slice_scenes.props_in_a_row())
        print_breakdown(
            f"a stroke over {len(stroke.props)} props of 2,560 faces, no physics", stage_breakdown(stroke, 9)
        )
        if "--cprofile" in sys.argv:
            print_cprofile(stroke)
    finally:
        blade_slice.unregister()


if __name__ == "__main__":
    main()
