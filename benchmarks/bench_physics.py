"""What physics adds to a blade stroke, at any frame and in scenes of many rigid bodies.

Each row times the cuts of one stroke with physics (pieces sent on their keyed
flights, `hand_over=False` as blade mode does) against the same stroke without
physics, in the same scene at the same frame, and the one re-run of the
simulation when blade mode ends against playing frames 1..F once. Read the
ratios; the milliseconds move with the machine.

Run: python benchmarks/bench_physics.py   (needs the bpy module)
"""

from __future__ import annotations

import pathlib
import statistics
import sys
import time

import bpy

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from blade_slice.cut import fragments, slicing  # noqa: E402
from blade_slice.physics import handoff, rigid_bodies, slow_motion  # noqa: E402
from blade_slice.ui.operators import cut_objects  # noqa: E402

BODIES = (1, 20, 100)
FRAMES = (2, 50, 150, 248)
REPEATS = 7
NORMAL = (0.8, 0.1, 0.3)


def new_scene(bodies: int) -> bpy.types.Scene:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    world = rigid_bodies.ensure_rigid_body_world(scene)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, -0.5))
    ground = bpy.context.object
    ground.scale = (60, 60, 1)
    world.collection.objects.link(ground)
    ground.rigid_body.type = "PASSIVE"
    for k in range(bodies - 1):  # the others fall and come to rest; the last body is a prop to cut
        bpy.ops.mesh.primitive_cube_add(size=0.8, location=(2.0 * (k % 10) - 9, 2.0 * (k // 10) + 4, 1 + k % 4))
        world.collection.objects.link(bpy.context.object)
    return scene


def add_prop(scene: bpy.types.Scene, location, segments: int = 64, rings: int = 21, body: bool = True):
    """A UV sphere prop (64 x 21 gives 2,560 faces)."""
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
    source.pop(handoff.HIDDEN_FROM_KEY, None)
    source.hide_set(False)


def cut_through(props, normal=NORMAL, options: slicing.SliceOptions | None = None, hand_over: bool = False) -> list:
    """One stroke's cuts across `props`, through the first one's origin, as blade mode makes them."""
    point = tuple(props[0].matrix_world.translation)
    options = options or slicing.SliceOptions()
    return cut_objects(bpy.context, props, point, normal, options, lambda *_: None, hand_over=hand_over)


def time_stroke(props, physics: bool) -> float:
    """The cuts of one stroke across `props`, undone afterwards."""
    options = slicing.SliceOptions(physics=physics, keep_source=True)
    began = time.perf_counter()
    made = cut_through(props, options=options)
    elapsed = time.perf_counter() - began
    by_source = {prop.name: [] for prop in props}
    for piece in made:
        by_source[piece[fragments.SOURCE_KEY]].append(piece)
    for prop in props:
        undo_cut(prop, by_source[prop.name])
    return elapsed


def compare_strokes(props) -> tuple[float, float]:
    """Median times of the stroke with and without physics, the two interleaved so load hits both alike."""
    with_physics, without = [], []
    for _ in range(REPEATS):
        without.append(time_stroke(props, physics=False))
        with_physics.append(time_stroke(props, physics=True))
    return statistics.median(with_physics), statistics.median(without)


def stroke_table() -> None:
    print("One stroke across one prop: with physics / without (ms), entering blade mode (ms); when blade mode")
    print("ends, keying the hand-over (ms) and its re-run / playing frames 1..F once with the same bodies")
    print(
        f"{'bodies':>6} {'frame':>5} {'physics':>8} {'without':>8} {'ratio':>6} {'enter':>6} {'keys':>6} {'re-run':>6}"
    )
    for bodies in BODIES:
        for frame in FRAMES:
            scene = new_scene(bodies)
            prop = add_prop(scene, (0, 0, 0.5))
            play(scene, 1, frame)  # live: Bullet stands at `frame`
            with_physics, without = compare_strokes([prop])
            began = time.perf_counter()
            slow_motion.begin_slow_motion(scene)
            enter = time.perf_counter() - began
            cut_through([prop])
            slow_motion.end_slow_motion(scene, settle=False)
            began = time.perf_counter()
            handoff.hand_over(scene)
            keys = time.perf_counter() - began
            began = time.perf_counter()
            rigid_bodies.simulate_to(scene, frame)
            rerun = time.perf_counter() - began
            began = time.perf_counter()  # playing 1..F once, in the scene as it is now
            rigid_bodies.simulate_to(scene, frame)
            replay = time.perf_counter() - began
            print(
                f"{bodies:6} {frame:5} {with_physics * 1e3:8.1f} {without * 1e3:8.1f} "
                f"{with_physics / without:6.2f} {enter * 1e3:6.1f} {keys * 1e3:6.1f} {rerun / replay:6.2f}"
            )


def twelve_props() -> None:
    scene = new_scene(21)
    props = [add_prop(scene, (1.2 * k - 6.6, -3, 0.5)) for k in range(12)]
    play(scene, 1, 120)
    with_physics, without = compare_strokes(props)
    print(
        f"\nA stroke across 12 props of 2,560 faces at frame 120 with 20 other bodies: "
        f"{with_physics * 1e3:.1f} ms with physics, {without * 1e3:.1f} ms without, "
        f"ratio {with_physics / without:.2f}"
    )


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
    with_physics, without = compare_strokes([prop])
    made = cut_through([prop], hand_over=True)
    frame = scene.frame_current
    steps = []
    for f in range(frame + 1, frame + 11):
        began = time.perf_counter()
        scene.frame_set(f)
        steps.append(time.perf_counter() - began)
    print(
        f"\nA {faces:,}-face prop ({2 * faces:,} triangles): {with_physics * 1e3:.0f} ms with physics, "
        f"{without * 1e3:.0f} ms without, ratio {with_physics / without:.2f}; its {len(made)} pieces: first step "
        f"{steps[0] * 1e3:.0f} ms, then {statistics.median(steps[1:]) * 1e3:.1f} ms per frame"
    )


def main() -> None:
    blade_slice.register()
    try:
        stroke_table()
        twelve_props()
        thirty_cuts()
        big_prop()
    finally:
        blade_slice.unregister()


if __name__ == "__main__":
    main()
