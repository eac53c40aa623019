"""Issue 18's table: the speed of a cut as a Blender user sees it, with today's figures.

Every figure is a ratio of two things run in this process, in turns, median of
`ROUNDS` (or more): read the ratios, the milliseconds move with the machine.

- blade.slice rows: bmesh `bisect_plane` + `triangle_fill` of both halves (`slice_scenes.bmesh_reference`)
  over `bpy.ops.blade.slice`, end to end (higher is better).
- The stroke: one stroke's cuts across 12 1,344-face props (`ui.operators.cut_objects`, no physics)
  over the sum of the core's cuts (`slice_mesh`) of the same 12 meshes (lower is better).
- A cut in a big file: what the cut (and the update after it) adds in a file of 2,000 more objects over an empty
  file, the files in turns, in relations rebuilds: what Blender's Duplicate adds there is 1 (`bench_big_file`;
  lower is better).
- Per-frame cost: simulating frames 1 to 120 of a scene whose 12 spheres were cut at frame 1 into 24
  pieces, over the same scene with the 12 spheres whole (lower is better).

Run: python benchmarks/bench_speed.py [WORD ...] [--against REVISION]   (needs the bpy module)
`python3.11 dev.py bench` runs it.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

import bpy  # isort: skip  (first: the bmesh module exists only once bpy is loaded)
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from benchmarks import bench_big_file, slice_scenes  # noqa: E402
from benchmarks.slice_scenes import STROKE_CO, STROKE_NO  # noqa: E402
from blade_slice.core.mesh.transforms import plane_to_local  # noqa: E402
from blade_slice.core.slice.slicer import slice_mesh  # noqa: E402
from blade_slice.cut import fragments, slicing  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402
from blade_slice.physics import rigid_bodies  # noqa: E402
from blade_slice.ui.operators import cut_objects  # noqa: E402
from tests.support.ground import passive_ground  # noqa: E402

ROUNDS = 5
PROPS = 12
FRAMES = 120


@dataclass(frozen=True)
class Row:
    measure: str
    before: str  # when issue 18 was filed
    target: str
    # Given the package as it was at the revision compared against (or None): today's figure, that
    # revision's (None where not measured), and what they are made of.
    run: Callable[[ModuleType | None], tuple[float, float | None, str]]
    meets: Callable[[float], bool]
    unit: str = "x"  # printed after the figure ("" for a count)


def bmesh_over_blade_slice(make: Callable[[], bpy.types.Object], physics: bool, rounds: int = ROUNDS):
    def run(base: ModuleType | None) -> tuple[float, float | None, str]:
        source = make()
        runs = [lambda: slice_scenes.time_reference(source), lambda: slice_scenes.time_blade_slice(source, physics)]
        if base is not None:
            runs.append(lambda: slice_scenes.time_slice_object(base.slice_object, source, physics))
        try:
            reference, ours, *theirs = slice_scenes.in_turns(runs, rounds)
        finally:
            fragments.remove_object(source)
        detail = f"bmesh {reference * 1e3:.0f} ms / blade.slice {ours * 1e3:.0f} ms"
        if theirs:
            detail += f" (slice_object at the base {theirs[0] * 1e3:.0f} ms)"
        return reference / ours, reference / theirs[0] if theirs else None, detail

    return run


# -- a stroke across 12 props --------------------------------------------------


def stroke_over_core(base: ModuleType | None) -> tuple[float, float | None, str]:
    props = slice_scenes.props_in_a_row(PROPS)
    stroke = slice_scenes.TimedStroke(props)
    cuts = []
    for prop in props:
        data, _ = mesh_io.read_mesh(prop)
        cuts.append((data, *plane_to_local(np.array(prop.matrix_world), STROKE_CO, STROKE_NO)))

    def core() -> None:
        for data, point, normal in cuts:
            slice_mesh(data, point, normal)

    runs = [stroke, slice_scenes.timed(core)]
    if base is not None:
        runs.append(slice_scenes.TimedStroke(props, base))
    try:
        blade, core_time, *theirs = slice_scenes.in_turns(runs, ROUNDS)
    finally:
        for prop in props:
            fragments.remove_object(prop)
    detail = f"stroke {blade * 1e3:.0f} ms / core {core_time * 1e3:.0f} ms"
    if theirs:
        detail += f" (the stroke at the base {theirs[0] * 1e3:.0f} ms)"
    return blade / core_time, theirs[0] / core_time if theirs else None, detail


# -- a cut in a big file -------------------------------------------------------

BIG_FILE = 2000


def big_file_over_empty(name: str):
    """What the cut `name` of `bench_big_file` adds in a file of BIG_FILE more objects over an empty file, in
    relations rebuilds: what Blender's own Duplicate adds there is one (any new object costs it; docs/speed.md,
    "A cut in a big file")."""

    def run(base: ModuleType | None) -> tuple[float, float | None, str]:
        prop = slice_scenes.triangulated_sphere(72, 70)
        props = slice_scenes.props_in_a_row(PROPS)
        runs = bench_big_file.measures(prop, props)
        try:
            times = bench_big_file.big_over_empty(
                {key: runs[key] for key in (bench_big_file.REFERENCE, name)}, BIG_FILE
            )
        finally:
            for obj in [prop, *props]:
                fragments.remove_object(obj)
        (empty, big), (duplicate_empty, duplicate_big) = times[name], times[bench_big_file.REFERENCE]
        detail = (
            f"{big * 1e3:.0f} ms / {empty * 1e3:.0f} ms, {big / empty:.1f}x (Blender's Duplicate: "
            f"{duplicate_big * 1e3:.0f} ms / {duplicate_empty * 1e3:.1f} ms)"
        )
        return (big - empty) / (duplicate_big - duplicate_empty), None, detail

    return run


def big_file_row(measure: str, before: str, cut: str) -> Row:
    """A row for the cut `cut` of `bench_big_file`: at most two rebuilds, what two new objects would cost."""
    return Row(measure, before, "<= 2", big_file_over_empty(cut), lambda rebuilds: rebuilds <= 2, unit="")


# -- per-frame cost of pieces --------------------------------------------------


def physics_scene(name: str, cut: bool) -> bpy.types.Scene:
    """A ground and 12 spheres resting on it as rigid bodies; with `cut`, each cut in two at frame 1."""
    scene = bpy.data.scenes.new(name)
    bpy.context.window.scene = scene
    world = rigid_bodies.ensure_rigid_body_world(scene)
    scene.frame_end = world.point_cache.frame_end = FRAMES
    passive_ground(world, 30)
    props = slice_scenes.props_in_a_row(PROPS)
    for prop in props:
        prop.location.z = 0.5
        world.collection.objects.link(prop)
    scene.frame_set(1)
    if cut:
        options = slicing.SliceOptions(physics=True, separation_speed=0.5)
        pieces = cut_objects(bpy.context, props, (0.0, 0.0, 0.55), (0.0, 0.2, 1.0), options, lambda *_: None)
        assert len(pieces) == 2 * PROPS, f"{len(pieces)} pieces"
    return scene


def play_afresh(scene: bpy.types.Scene) -> None:
    """Frames 1 to FRAMES simulated again: a change to the world outdates its cache."""
    bpy.context.window.scene = scene
    world = scene.rigidbody_world
    world.solver_iterations = world.solver_iterations
    for frame in range(1, FRAMES + 1):
        scene.frame_set(frame)


def pieces_over_whole(base: ModuleType | None) -> tuple[float, float | None, str]:
    whole, cut = physics_scene("whole", cut=False), physics_scene("cut", cut=True)
    whole_time, cut_time = slice_scenes.in_turns(
        [slice_scenes.timed(lambda: play_afresh(whole)), slice_scenes.timed(lambda: play_afresh(cut))], ROUNDS
    )
    return cut_time / whole_time, None, f"24 pieces {cut_time * 1e3:.0f} ms / 12 whole {whole_time * 1e3:.0f} ms"


ROWS = (
    Row(
        "`blade.slice`, 261k-triangle UV sphere, vs bmesh bisect + fill (both halves), no physics",
        "5.6-7.6x",
        ">= 12x",
        bmesh_over_blade_slice(lambda: slice_scenes.triangulated_sphere(512, 256), physics=False),
        lambda ratio: ratio >= 12,
    ),
    Row(
        "the same, with rigid bodies on",
        "3.1-4.6x",
        ">= 8x",
        bmesh_over_blade_slice(lambda: slice_scenes.triangulated_sphere(512, 256), physics=True),
        lambda ratio: ratio >= 8,
    ),
    Row(
        "1M-triangle sphere, no physics, vs bmesh",
        "5.7-6.2x",
        ">= 12x",
        bmesh_over_blade_slice(lambda: slice_scenes.triangulated_sphere(1024, 512), physics=False),
        lambda ratio: ratio >= 12,
    ),
    Row(
        "Suzanne subdivided to 252k triangles (open, halves in parts), no physics, vs bmesh",
        "2.5x",
        ">= 10x",
        bmesh_over_blade_slice(slice_scenes.subdivided_suzanne, physics=False),
        lambda ratio: ratio >= 10,
    ),
    Row(
        "a 10k-triangle prop with rigid bodies, vs bmesh bisect + fill",
        "0.3-0.4x",
        ">= 3x",
        bmesh_over_blade_slice(lambda: slice_scenes.triangulated_sphere(72, 70), physics=True, rounds=3 * ROUNDS),
        lambda ratio: ratio >= 3,
    ),
    Row(
        "a stroke over 12 1,344-face props, no physics, over the core's cuts of them",
        "3.3x",
        "<= 1.5x",
        stroke_over_core,
        lambda ratio: ratio <= 1.5,
    ),
    big_file_row(
        f"a cut of the 10k prop with rigid bodies in a file of {BIG_FILE:,} more objects: what it adds there, in"
        " relations rebuilds (Blender's Duplicate adds 1)",
        "1.40 (cec65d3)",
        bench_big_file.CUT_PHYSICS,
    ),
    big_file_row("the same, no physics", "1.14 (cec65d3)", bench_big_file.CUT),
    big_file_row(
        f"a stroke over 12 props with rigid bodies in a file of {BIG_FILE:,} more objects: what it adds there",
        "13.4 (cec65d3)",
        bench_big_file.STROKE_PHYSICS,
    ),
    Row(
        "frames 1-120 with 24 half-sphere pieces, over the same with the 12 whole spheres",
        "not measured",
        "<= 1.3x",
        pieces_over_whole,
        lambda ratio: ratio <= 1.3,
    ),
)


def main() -> None:
    arguments = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    arguments.add_argument("words", nargs="*", help="only the rows whose measure has one of these words")
    arguments.add_argument("--against", metavar="REVISION", help="also time slice_object as it was at REVISION")
    args = arguments.parse_args()
    base = slice_scenes.fresh_session(args.against)
    began = time.perf_counter()
    try:
        print(f"issue 18 (ratios in one process, in turns, median of {ROUNDS}; the milliseconds move with the load)")
        print(f"| measure | before | {f'{args.against} today | ' if base else ''}now | target | met | made of |")
        print(f"|---|---|{'---|' if base else ''}---|---|---|---|")
        for row in ROWS:
            if args.words and not any(word in row.measure for word in args.words):
                continue
            ratio, then, detail = row.run(base)
            met = "yes" if row.meets(ratio) else "no"
            then_cell = ("-" if then is None else f"{then:.2f}{row.unit}") + " | " if base else ""
            cells = [row.measure, row.before, f"{then_cell}{ratio:.2f}{row.unit}", row.target, met, detail]
            print(f"| {' | '.join(cells)} |", flush=True)
    finally:
        blade_slice.unregister()
    print(f"({time.perf_counter() - began:.0f} s)")


if __name__ == "__main__":
    main()
