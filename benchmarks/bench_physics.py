"""What physics adds to a blade stroke, and what leaving blade mode costs, at any frame and body count.

Each row times the cuts of one stroke with physics (the pieces become bodies
at once) against the same stroke without physics, in the same scene at the
same frame, interleaved, median of 7 (`--repeats`): the cuts alone, and from
an evaluated scene until it is evaluated again for drawing (`time_stroke`);
then entering blade mode, a cut, five slow frames, and leaving, which only
eases time back (and steps no frame). Read the ratios; the milliseconds move
with the machine.

With `--against REVISION` the table also times the strokes as they were at
REVISION (the package imported from `git archive`, as bench_speed does), in the
same turns.

Run: python benchmarks/bench_physics.py [--against REVISION] [--repeats N]   (needs the bpy module)
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import pathlib
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import bpy

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from benchmarks import slice_scenes  # noqa: E402
from blade_slice.cut import fragments, slicing  # noqa: E402
from blade_slice.physics import collision_shapes, handoff, motion_record, rigid_bodies, slow_motion  # noqa: E402
from blade_slice.ui.operators import cut_objects  # noqa: E402
from tests.support.ground import passive_ground  # noqa: E402

BODIES = (1, 101)  # the prop alone, and with 100 others
FRAMES = (10, 120, 240)
SCENE_END = 300
REPEATS = 7
NORMAL = (0.8, 0.1, 0.3)


def new_scene(bodies: int) -> bpy.types.Scene:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    world = rigid_bodies.ensure_rigid_body_world(scene)
    scene.frame_end = world.point_cache.frame_end = SCENE_END
    passive_ground(world, 60)
    for k in range(bodies - 1):  # the others fall and come to rest; the last body is a prop to cut
        bpy.ops.mesh.primitive_cube_add(size=0.8, location=(2.0 * (k % 10) - 9, 2.0 * (k // 10) + 4, 1 + k % 4))
        world.collection.objects.link(bpy.context.object)
    return scene


def add_prop(scene: bpy.types.Scene, location, segments: int = 64, rings: int = 21, body: bool = True):
    """A UV sphere prop (64 x 21 gives 1,344 faces, 2,560 triangles)."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=0.5, location=location)
    prop = bpy.context.object
    if body:
        scene.rigidbody_world.collection.objects.link(prop)
    return prop


def play(scene: bpy.types.Scene, first: int, last: int) -> float:
    began = time.perf_counter()
    for frame in range(first, last + 1):
        scene.frame_set(frame)
    return time.perf_counter() - began


def undo_cut(source: bpy.types.Object, made: list) -> None:
    """Put the scene back as before the cut, so the same cut can be timed again."""
    for piece in made:
        fragments.remove_object(piece)
    source.animation_data_clear()  # its keys of the cut: hidden, out of the simulation
    source.hide_viewport = source.hide_render = False


@dataclass(frozen=True)
class Tree:
    """The package whose strokes are timed: this tree's, or another revision's (`--against`)."""

    options: type
    cut_objects: Callable


THIS_TREE = Tree(slicing.SliceOptions, cut_objects)


def tree_at(revision: str) -> Tree:
    """The package as it was at `revision`. It is not registered, so it would never record where Bullet stands
    and would re-run the simulation at every cut: it reads this tree's record instead (motion_record's
    functions must be the same at both)."""
    slice_scenes.package_at(revision)
    record = importlib.import_module("blade_slice_base.physics.motion_record")
    for name in ("bullet_is_live", "mark_live", "recorded_motions", "motions_looking_back"):
        setattr(record, name, getattr(motion_record, name))
    return Tree(
        importlib.import_module("blade_slice_base.cut.slicing").SliceOptions,
        importlib.import_module("blade_slice_base.ui.operators").cut_objects,
    )


def cut_through(props, normal=NORMAL, options=None, tree: Tree = THIS_TREE) -> list:
    """One stroke's cuts across `props`, through the first one's origin, as blade mode makes them."""
    point = tuple(props[0].matrix_world.translation)
    options = options or tree.options()
    return tree.cut_objects(bpy.context, props, point, normal, options, lambda *_: None)


def time_stroke(props, physics: bool, drawn: bool = False, tree: Tree = THIS_TREE) -> float:
    """The cuts of one stroke across `props`, undone afterwards.

    `drawn`: from an evaluated scene until it is evaluated again, as the viewport does before it draws the
    pieces. The new objects' depsgraph relations are rebuilt then, 6.6 ms with 101 bodies, whether they are
    bodies or not: a stroke with physics pays that inside (its pieces must be evaluated before the next step),
    one without only at the next redraw.
    """
    options = tree.options(physics=physics, keep_source=True)
    if drawn:
        bpy.context.view_layer.update()
    began = time.perf_counter()
    made = cut_through(props, options=options, tree=tree)
    if drawn:
        bpy.context.view_layer.update()
    elapsed = time.perf_counter() - began
    by_source = {prop.name: [] for prop in props}
    for piece in made:
        by_source[piece[fragments.SOURCE_KEY]].append(piece)
    for prop in props:
        undo_cut(prop, by_source[prop.name])
    return elapsed


# Seconds of each call of the stages a piece's launch is made of, while `timing_stages` is on.
STAGES = {"collision set-up": (collision_shapes, "setup_collision"), "launch keys": (handoff, "_key_launch")}
stage_times: dict[str, list[float]] = {name: [] for name in STAGES}


@contextlib.contextmanager
def timing_stages() -> Iterator[None]:
    """Time every call of the STAGES (each is looked up on its module when called)."""
    originals = {name: getattr(module, attribute) for name, (module, attribute) in STAGES.items()}

    def timed(name: str, function):
        def call(*args, **kwargs):
            began = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                stage_times[name].append(time.perf_counter() - began)

        return call

    for name, (module, attribute) in STAGES.items():
        setattr(module, attribute, timed(name, originals[name]))
    try:
        yield
    finally:
        for name, (module, attribute) in STAGES.items():
            setattr(module, attribute, originals[name])


def compare_strokes(props, base: Tree | None = None) -> tuple[float, ...]:
    """Median times of the stroke with and without physics, alone and until drawn (`time_stroke`), and at the
    `base` with and without, all interleaved so load hits them alike."""
    times: list[list[float]] = [[], [], [], [], [], []]
    for _ in range(REPEATS):
        times[1].append(time_stroke(props, physics=False))
        with timing_stages():
            times[0].append(time_stroke(props, physics=True))
        times[3].append(time_stroke(props, physics=False, drawn=True))
        times[2].append(time_stroke(props, physics=True, drawn=True))
        if base is not None:
            times[5].append(time_stroke(props, physics=False, tree=base))
            times[4].append(time_stroke(props, physics=True, tree=base))
    return tuple(statistics.median(t) if t else float("nan") for t in times)


def ratios(props) -> str:
    """The stroke with physics against without, alone and until drawn."""
    with_physics, without, drawn_with, drawn_without, *_ = compare_strokes(props)
    return (
        f"{with_physics * 1e3:.1f} ms with physics, {without * 1e3:.1f} ms without, ratio "
        f"{with_physics / without:.2f}; until drawn {drawn_with * 1e3:.1f} and {drawn_without * 1e3:.1f} ms, "
        f"ratio {drawn_with / drawn_without:.2f}"
    )


def stroke_table(base: Tree | None = None) -> None:
    print("One stroke across one prop: with physics / without (ms), alone and until drawn (`time_stroke`);")
    print("entering blade mode, and leaving it after the cut and five slow frames (ms), against 50 ms + 1 ms per")
    print("piece; frames stepped while leaving")
    print(
        f"{'bodies':>6} {'frame':>5} {'physics':>8} {'without':>8} {'ratio':>6} {'drawn':>8} {'without':>8} "
        f"{'ratio':>6} {'enter':>6} {'leave':>6} {'bound':>6} {'steps':>5}"
        + ("  base: ratio, physics now/base" if base else "")
    )
    for bodies in BODIES:
        for frame in FRAMES:
            scene = new_scene(bodies)
            prop = add_prop(scene, (0, 0, 0.5))
            play(scene, 1, frame)  # live: Bullet stands at `frame`
            with_physics, without, drawn_with, drawn_without, base_with, base_without = compare_strokes([prop], base)
            began = time.perf_counter()
            slow_motion.begin_slow_motion(scene)
            enter = time.perf_counter() - began
            pieces = cut_through([prop])
            play(scene, frame + 1, frame + 5)
            steps = []
            bpy.app.handlers.frame_change_pre.append(lambda scene, *_, steps=steps: steps.append(scene.frame_current))
            began = time.perf_counter()
            slow_motion.end_slow_motion(scene)
            leave = time.perf_counter() - began
            bpy.app.handlers.frame_change_pre.pop()
            print(
                f"{bodies:6} {frame:5} {with_physics * 1e3:8.1f} {without * 1e3:8.1f} "
                f"{with_physics / without:6.2f} {drawn_with * 1e3:8.1f} {drawn_without * 1e3:8.1f} "
                f"{drawn_with / drawn_without:6.2f} {enter * 1e3:6.1f} {leave * 1e3:6.1f} {50 + len(pieces):6d} "
                f"{len(steps):5d}"
                + (f"  {base_with / base_without:6.2f} {with_physics / base_with:6.2f}" if base else "")
            )
    stages = ", ".join(f"{name} {statistics.median(times) * 1e3:.2f} ms" for name, times in stage_times.items())
    print(f"Per piece of these strokes (median): {stages}")


def twelve_props() -> None:
    scene = new_scene(21)
    props = [add_prop(scene, (1.2 * k - 6.6, -3, 0.5)) for k in range(12)]
    play(scene, 1, 120)
    print(f"\nA stroke across 12 1,344-face props at frame 120 with 20 other bodies: {ratios(props)}")


def thirty_cuts() -> None:
    scene = new_scene(20)
    props = [add_prop(scene, (1.2 * k - 6.6, -3, 0.5)) for k in range(6)]
    play(scene, 1, 40)
    slow_motion.begin_slow_motion(scene)
    times = []
    newest = props[0]
    for k in range(30):
        scene.frame_set(41 + k)
        target = newest if k % 2 else props[k % len(props)]
        if target.name not in bpy.data.objects or target.hide_get():
            target = newest
        began = time.perf_counter()
        made = cut_through([target], normal=(0.3 + 0.1 * k, 1.0, 0.2))
        times.append(time.perf_counter() - began)
        newest = made[0] if made else newest
    first, last = statistics.median(times[:5]), statistics.median(times[-5:])
    print(
        f"\n30 cuts in one stay in blade mode, one per frame: first five {first * 1e3:.1f} ms, "
        f"last five {last * 1e3:.1f} ms (median), ratio {last / first:.2f}"
    )


def big_prop() -> None:
    scene = new_scene(1)
    prop = add_prop(scene, (0, 0, 3), segments=406, rings=406)
    faces = len(prop.data.polygons)
    play(scene, 1, 10)
    measured = ratios([prop])
    made = cut_through([prop])
    frame = scene.frame_current
    steps = []
    for f in range(frame + 1, frame + 11):
        began = time.perf_counter()
        scene.frame_set(f)
        steps.append(time.perf_counter() - began)
    print(
        f"\nA {faces:,}-face prop ({2 * faces:,} triangles): {measured}; its {len(made)} pieces: first step "
        f"{steps[0] * 1e3:.0f} ms, then {statistics.median(steps[1:]) * 1e3:.1f} ms per frame"
    )


def main() -> None:
    global REPEATS
    arguments = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    arguments.add_argument("--against", metavar="REVISION", help="also time the strokes as they were at REVISION")
    arguments.add_argument("--repeats", type=int, default=REPEATS, help=f"rounds of each median (default {REPEATS})")
    args = arguments.parse_args()
    REPEATS = args.repeats
    blade_slice.register()
    try:
        stroke_table(tree_at(args.against) if args.against else None)
        twelve_props()
        thirty_cuts()
        big_prop()
    finally:
        blade_slice.unregister()


if __name__ == "__main__":
    main()
