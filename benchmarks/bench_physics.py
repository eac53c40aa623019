"""What physics adds to a blade stroke, and what leaving blade mode costs, at any frame and body count.

Each row times the cuts of one stroke with physics (the pieces become bodies
at once) against the same stroke without physics, in the same scene at the
same frame, interleaved, median of 7; then entering blade mode, a cut, five
slow frames, and leaving, which only eases time back (and steps no frame).
Read the ratios; the milliseconds move with the machine.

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
from blade_slice.physics import rigid_bodies, slow_motion  # noqa: E402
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
    source.animation_data_clear()  # its keys of the cut: hidden, out of the simulation
    source.hide_viewport = source.hide_render = False


def cut_through(props, normal=NORMAL, options: slicing.SliceOptions | None = None) -> list:
    """One stroke's cuts across `props`, through the first one's origin, as blade mode makes them."""
    point = tuple(props[0].matrix_world.translation)
    options = options or slicing.SliceOptions()
    return cut_objects(bpy.context, props, point, normal, options, lambda *_: None)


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
    print("One stroke across one prop: with physics / without (ms); entering blade mode, and leaving it after")
    print("the cut and five slow frames (ms), against 50 ms + 1 ms per piece; frames stepped while leaving")
    print(
        f"{'bodies':>6} {'frame':>5} {'physics':>8} {'without':>8} {'ratio':>6} {'enter':>6} {'leave':>6} "
        f"{'bound':>6} {'steps':>5}"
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
                f"{with_physics / without:6.2f} {enter * 1e3:6.1f} {leave * 1e3:6.1f} {50 + len(pieces):6d} "
                f"{len(steps):5d}"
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
    made = cut_through([prop])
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
