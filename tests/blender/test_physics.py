"""Physics of a cut: pieces in the simulation from the cut on, replays, momentum, re-cut velocities, the timeline."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from mathutils import Vector  # noqa: E402

from blade_slice import compat  # noqa: E402
from blade_slice.cut import slicing  # noqa: E402
from blade_slice.physics import handoff, live_run, motion_record, rigid_bodies, slow_motion  # noqa: E402
from blade_slice.ui.operators import cut_objects  # noqa: E402

GRAVITY = 9.81


@pytest.fixture(scope="module", autouse=True)
def registered():
    for module in (motion_record, live_run, slow_motion):
        module.register()
    yield
    for module in (slow_motion, live_run, motion_record):
        module.unregister()


@pytest.fixture
def scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    rigid_bodies.ensure_rigid_body_world(scene)
    return scene


def box(scene, location, size=1.0, scale=(1.0, 1.0, 1.0), passive=False, body=True, name="Box"):
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    obj = bpy.context.object
    obj.name = name
    obj.scale = scale
    bpy.context.view_layer.update()
    if body:
        scene.rigidbody_world.collection.objects.link(obj)
        obj.rigid_body.type = "PASSIVE" if passive else "ACTIVE"
    return obj


def ground(scene):
    return box(scene, (0, 0, -0.5), scale=(30, 30, 1), passive=True, name="Ground")


def play(scene, frames, objects):
    """Step frame by frame and record each object's world location per frame."""
    path = {obj.name: {} for obj in objects}
    for f in frames:
        scene.frame_set(f)
        for obj in objects:
            path[obj.name][f] = np.array(obj.matrix_world.translation)
    return path


def largest_gap(a, b):
    return max(np.abs(a[name][f] - b[name][f]).max() for name in a for f in a[name] if f in b.get(name, {}))


def cut(objects, point, normal, reports=None, **options):
    """Cut like a blade stroke; returns the new pieces."""
    reports = [] if reports is None else reports
    made = cut_objects(
        bpy.context,
        objects,
        tuple(point),
        tuple(normal),
        slicing.SliceOptions(**options),
        lambda kinds, message: reports.append(message),
    )
    assert made, reports
    return made


def velocity(path, name, frame, scene):
    """Velocity between `frame` and the next, in simulation time."""
    step = rigid_bodies.frame_time(scene) * rigid_bodies.time_scale_at(scene, frame + 1)
    return (path[name][frame + 1] - path[name][frame]) / step


def replay_from_start(scene, last, objects):
    """Free the simulation and play it again from the first frame, as a render or a second playback does."""
    world = scene.rigidbody_world
    world.time_scale = world.time_scale  # any change to the world frees the cache at the next start
    return play(scene, range(world.point_cache.frame_start, last + 1), objects)


# -- bodies ---------------------------------------------------------------------------


def test_world_is_made_once_with_its_collection():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    assert scene.rigidbody_world is None
    world = rigid_bodies.ensure_rigid_body_world(scene)
    collection = world.collection
    assert collection is not None
    assert rigid_bodies.ensure_rigid_body_world(scene).collection == collection
    assert len(bpy.data.collections) == 1


def test_options_come_from_an_active_source(scene):
    source = box(scene, (0, 0, 0), size=2.0)
    body = source.rigid_body
    body.mass, body.friction, body.restitution = 16.0, 0.2, 0.7
    body.linear_damping, body.angular_damping = 0.3, 0.4
    body.collision_collections[3] = True
    options = rigid_bodies.body_options_for(source, source_volume=8.0)
    assert options.density == pytest.approx(2.0)
    assert rigid_bodies.body_options_for(source).density == pytest.approx(2.0)  # volume read from the mesh
    assert rigid_bodies.body_options_for(source, density=300.0).density == 300.0
    assert (options.friction, options.restitution) == pytest.approx((0.2, 0.7))
    assert (options.linear_damping, options.angular_damping) == pytest.approx((0.3, 0.4))
    assert options.collision_collections[0] and options.collision_collections[3]
    assert rigid_bodies.RigidBodyOptions.from_dict(options.as_dict()) == options
    with pytest.raises(ValueError, match="volume"):
        rigid_bodies.body_options_for(source, source_volume=0.0)


def test_options_without_an_active_source_use_the_preference(scene):
    plain = box(scene, (0, 0, 0), body=False)
    wall = box(scene, (5, 0, 0), passive=True)
    wall.rigid_body.mass = 50.0
    wall.rigid_body.friction = 0.9
    preference = rigid_bodies.get_preferences().density
    assert rigid_bodies.body_options_for(plain).density == preference
    assert rigid_bodies.body_options_for(wall).density == preference
    assert rigid_bodies.body_options_for(wall).friction == pytest.approx(0.9)
    assert rigid_bodies.body_options_for(plain).friction == rigid_bodies.RigidBodyOptions().friction
    assert rigid_bodies.collections_in_play(wall)[0]
    with pytest.raises(ValueError, match="'Box' is no rigid body"):
        rigid_bodies.collections_in_play(plain)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"collision_shape": "BOX"}, "collision_shape"),
        ({"density": 0.0}, "density"),
        ({"collision_collections": (False,) * 19 + (True,)}, "collision collection"),
    ],
)
def test_bad_options_are_refused(change, message):
    with pytest.raises(ValueError, match=message):
        rigid_bodies.RigidBodyOptions(**change)


def test_a_fragment_body_gets_its_mass_and_options(scene):
    piece = box(scene, (0, 0, 0), body=False)
    body = rigid_bodies.make_fragment_body(scene, piece, 175.0, rigid_bodies.RigidBodyOptions(friction=0.3))
    assert piece.name in scene.rigidbody_world.collection.objects
    assert (body.type, body.kinematic, body.mass) == ("ACTIVE", False, pytest.approx(175.0))
    assert body.friction == pytest.approx(0.3)
    with pytest.raises(ValueError, match="mass"):
        rigid_bodies.make_fragment_body(scene, box(scene, (3, 0, 0), body=False), 0.0, rigid_bodies.RigidBodyOptions())
    empty = bpy.data.objects.new("Empty", None)
    scene.collection.objects.link(empty)
    with pytest.raises(ValueError, match="meshes"):
        rigid_bodies.make_fragment_body(scene, empty, 1.0, rigid_bodies.RigidBodyOptions())


def test_pieces_weigh_what_the_source_weighed(scene):
    source = box(scene, (0, 0, 5), size=2.0)
    source.rigid_body.mass = 8.0  # density 1 kg/m^3
    pieces = cut([source], (0.5, 0, 5), (1, 0, 0))
    masses = sorted(piece.rigid_body.mass for piece in pieces)
    assert masses == pytest.approx([2.0, 6.0])


# -- pieces join the simulation at the cut --------------------------------------------------


def count_frame_changes():
    changes = []

    def counter(scene, *args):
        changes.append(scene.frame_current)

    bpy.app.handlers.frame_change_pre.append(counter)
    return changes, lambda: bpy.app.handlers.frame_change_pre.remove(counter)


def test_a_cut_makes_bodies_at_once_and_re_runs_nothing(scene):
    ground(scene)
    bodies = [box(scene, (3 * (k % 4) - 4, 3 * (k // 4), 0.5 + k % 2), name=f"Body{k}") for k in range(12)]
    play(scene, range(1, 121), [])
    assert motion_record.bullet_is_live(scene)
    changes, stop = count_frame_changes()
    try:
        assert slow_motion.begin_slow_motion(scene)
        pieces = cut([bodies[0]], bodies[0].matrix_world.translation, (1, 0, 0.2))
        pieces += cut([pieces[0]], pieces[0].matrix_world.translation, (0, 1, 0))  # again, same frame
        assert slow_motion.end_slow_motion(scene)
    finally:
        stop()
    assert changes == []
    world_bodies = set(scene.rigidbody_world.collection.objects)
    assert all(piece in world_bodies and piece.rigid_body.kinematic for piece in pieces)  # parked until launch
    assert all(piece.rigid_body.collision_collections[rigid_bodies.GHOST_COLLECTION] for piece in pieces)


def test_a_scrubbed_simulation_is_re_run_once_when_blade_mode_slows_it(scene):
    falling = box(scene, (0, 0, 40))
    play(scene, range(1, 41), [])
    scene.frame_set(1)
    play(scene, range(2, 16), [])  # read back from the cache: Bullet still stands at frame 40
    assert not motion_record.bullet_is_live(scene)
    slow_motion.begin_slow_motion(scene)
    assert motion_record.bullet_is_live(scene)
    replayed = play(scene, range(16, 30), [falling])

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    rigid_bodies.ensure_rigid_body_world(scene)
    falling = box(scene, (0, 0, 40))
    play(scene, range(1, 16), [])
    slow_motion.begin_slow_motion(scene)
    fresh = play(scene, range(16, 30), [falling])
    assert largest_gap(replayed, fresh) < 1e-4  # a stale Bullet would be 11 m off


def stay_with_cuts(scene, enter=120):
    """A stay in keyed slow motion over a scene of bodies: a prop cut, a piece of it cut again twice, then
    left and played on; returns the live paths, the tracked objects, the last frame.

    Piles of pieces replay less exactly (docs/physics.md): a box lying on the prop, or pieces cut again on
    the very next frames, made replays differ by 1 mm to 17 cm."""
    ground(scene)
    others = [
        box(scene, (2.2 * (k % 5) - 4.4, 2.2 * (k // 5) + 3, 0.5 + 0.7 * (k % 3)), name=f"Body{k}") for k in range(20)
    ]
    target = box(scene, (0, 0, 0.5), name="Target")
    play(scene, range(1, enter), [])
    slow_motion.begin_slow_motion(scene)
    tracked = others
    live = play(scene, [enter], tracked)
    pieces = cut([target], target.matrix_world.translation, (1, 0, 0.3))
    for frame in range(enter + 1, enter + 30):
        scene.frame_set(frame)
        if frame in (enter + 5, enter + 10):  # the newest piece again, once it flies, then again
            newest = pieces.pop(0)
            pieces += cut([newest], newest.matrix_world.translation, (0.3, 1, 0.2), separation_speed=3.0)
        for obj in tracked + pieces:
            live.setdefault(obj.name, {})[frame] = np.array(obj.matrix_world.translation)
    slow_motion.end_slow_motion(scene)
    leave = scene.frame_current
    after = play(scene, range(leave + 1, leave + 40), tracked + pieces)
    for name, frames in after.items():
        live.setdefault(name, {}).update(frames)
    return live, tracked + pieces, leave + 39


def test_a_stay_in_blade_mode_replays_as_the_artist_saw_it(scene):
    live, tracked, last = stay_with_cuts(scene)
    for _ in range(2):
        replay = replay_from_start(scene, last, tracked)
        assert largest_gap(live, replay) < 1e-3
    # nothing sank into the ground it stood on
    assert min(p[2] for name in replay for p in replay[name].values()) > 0.0


def test_a_saved_stay_replays_the_same_after_reopening(scene, tmp_path):
    live, tracked, last = stay_with_cuts(scene, enter=30)
    path = str(tmp_path / "stay.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    names = [obj.name for obj in tracked]
    for _ in range(2):
        bpy.ops.wm.open_mainfile(filepath=path)
        scene = bpy.context.scene
        replay = replay_from_start(scene, last, [scene.objects[name] for name in names])
        assert largest_gap(live, replay) < 1e-3


def test_pieces_collide_with_each_other_and_the_ground_during_a_stay(scene):
    ground(scene)
    source = box(scene, (0, 0, 0.5), name="Source")
    wall = box(scene, (0.62, 0, 0.5), size=0.2, name="Neighbour")  # 7 cm from the source's side
    play(scene, range(1, 10), [])
    slow_motion.begin_slow_motion(scene)
    pieces = cut([source], (0, 0, 0.5), (1, 0, 0), separation_speed=2.0)
    right = max(pieces, key=lambda piece: piece.matrix_world.translation.x)
    path = play(scene, range(10, 90), [right, wall] + list(pieces))
    # the piece reached the neighbour within the stay and pushed it, slowly
    assert path[wall.name][89][0] > 0.62 + 0.01
    assert max(np.linalg.norm(velocity(path, wall.name, f, scene)) for f in range(10, 88)) < 2.0
    assert min(p[2] for piece in pieces for p in path[piece.name].values()) > 0.3  # none sank


def test_pieces_of_a_resting_prop_rest_on_the_ground(scene):
    ground(scene)
    source = box(scene, (0, 0, 0.5), name="Source")
    play(scene, range(1, 7), [])
    pieces = cut([source], (0, 0, 0.5), (1, 0, 0), separation_speed=1.0)
    end = 60
    path = play(scene, range(7, end + 1), pieces)
    for piece in pieces:
        last, before = path[piece.name][end], path[piece.name][end - 1]
        assert np.linalg.norm(last - before) / rigid_bodies.frame_time(scene) < 0.02  # at rest, no jitter
        assert last[2] == pytest.approx(0.5, abs=2e-3)
        assert abs(last[1]) < 0.01


def lowest_vertex(obj):
    matrix = np.array(obj.matrix_world)
    corners = np.array([vertex.co for vertex in obj.data.vertices])
    return float((corners @ matrix[:3, :3].T + matrix[:3, 3])[:, 2].min())


@pytest.mark.parametrize("shape", ["CONVEX_HULL", "MESH"])
@pytest.mark.parametrize("time_scale, frames", [(1.0, 90), (0.1, 600)])
def test_litre_wedges_never_fall_through_a_ground_plane(scene, shape, time_scale, frames):
    """Two wedges of a tumbling 2-litre cube, cut in the air, land on a plane of no thickness and stay on it."""
    scene.rigidbody_world.time_scale = time_scale
    scene.frame_end = scene.rigidbody_world.point_cache.frame_end = frames + 10
    bpy.ops.mesh.primitive_plane_add(size=20)
    plane = bpy.context.object
    scene.rigidbody_world.collection.objects.link(plane)
    plane.rigid_body.type, plane.rigid_body.collision_shape = "PASSIVE", shape
    source = box(scene, (0, 0, 1.0), size=0.127, name="Source")
    source.rotation_euler = (0.3, 0.2, 0.1)
    play(scene, range(1, 6), [])
    pieces = cut([source], source.matrix_world.translation, (1, 1, 0), separation_speed=2.0)
    assert len(pieces) == 2
    lowest = []
    for frame in range(6, frames + 1):
        scene.frame_set(frame)
        lowest.append(min(lowest_vertex(piece) for piece in pieces))
    assert min(lowest) > -0.01
    assert lowest[-1] < 0.05  # they did land


# -- separation and momentum --------------------------------------------------------------


@pytest.mark.parametrize("time_scale", [1.0, 0.1])
def test_the_sides_part_at_the_asked_speed(scene, time_scale):
    scene.rigidbody_world.time_scale = time_scale
    source = box(scene, (0, 0, 30), name="Source")
    source.rigid_body.linear_damping = 0.0  # so the speed after the release is the speed handed over
    cut_frame, speed = 6, 3.0
    play(scene, range(1, cut_frame + 1), [source])
    pieces = cut([source], source.matrix_world.translation, (1, 0, 0), separation_speed=speed)
    release = handoff.release_frame(cut_frame)
    path = play(scene, range(cut_frame, release + 6), pieces)
    a, b = (piece.name for piece in pieces)
    for frame in range(cut_frame + 1, release + 5):  # from the kinematic step on
        relative = velocity(path, a, frame, scene) - velocity(path, b, frame, scene)
        assert relative[0] == pytest.approx(speed, rel=1e-3), frame
    # slow motion looks slow: the gap grows by speed x frame time x time scale per frame
    step = rigid_bodies.frame_time(scene) * time_scale
    assert (path[a][release + 5] - path[b][release + 5])[0] - (path[a][release] - path[b][release])[0] == (
        pytest.approx(5 * speed * step, rel=1e-3)
    )
    z = [path[a][f][2] for f in range(release, release + 4)]
    assert [(z[i + 2] - 2 * z[i + 1] + z[i]) / step**2 for i in range(2)] == pytest.approx([-GRAVITY] * 2, rel=0.05)


def test_an_unequal_cut_keeps_the_momentum(scene):
    scene.use_gravity = False
    source = box(scene, (0, 0, 3), size=2.0, body=False, name="Plain")  # at rest; 1000 kg/m^3 by default
    pieces = cut([source], (-0.5, 0.0, 3.0), (1, 0, 0), separation_speed=4.0)
    masses = {piece.name: piece.rigid_body.mass for piece in pieces}
    assert sorted(masses.values()) == pytest.approx([2000.0, 6000.0])
    path = play(scene, range(1, 20), pieces)
    momentum = sum(masses[name] * velocity(path, name, 15, scene) for name in masses)
    pushed = min(masses.values()) * 3.0  # the lighter side gets 3 m/s
    assert np.linalg.norm(momentum) < 0.05 * pushed
    slow, fast = sorted(abs(velocity(path, name, 15, scene)[0]) for name in masses)
    assert fast / slow == pytest.approx(3.0, rel=1e-3)  # the lighter side three times as fast
    dynamic = 15.5 - (handoff.release_frame(1) - 1)  # steps damped, to the middle of the one measured
    damped = (1.0 - rigid_bodies.RigidBodyOptions().linear_damping) ** (dynamic * rigid_bodies.frame_time(scene))
    assert slow + fast == pytest.approx(4.0 * damped, rel=1e-3)


def test_spin_and_momentum_are_carried_through_a_cut(scene):
    scene.use_gravity = False
    source = box(scene, (0, 0, 2), name="Source")
    source.rigid_body.kinematic = True  # animated: thrown at 3 m/s along x while turning at 4.8 rad/s about z
    for frame in (1, 11):
        source.location.x = 3.0 * (frame - 1) / 24
        source.rotation_euler.z = 0.2 * (frame - 1)
        source.keyframe_insert("location", frame=frame)
        source.keyframe_insert("rotation_euler", frame=frame)
    for curve in compat.action_fcurves(source.animation_data):
        for point in curve.keyframe_points:
            point.interpolation = "LINEAR"
    play(scene, range(1, 9), [])
    motion = handoff.source_motions([source], scene)[0]
    assert motion.linear == pytest.approx([3.0, 0.0, 0.0], abs=1e-3)
    assert motion.angular == pytest.approx([0.0, 0.0, 4.8], abs=1e-3)
    pieces = cut([source], source.matrix_world.translation + Vector((0.2, 0, 0)), (0, 0, 1), separation_speed=2.0)
    for piece in pieces:
        piece.rigid_body.linear_damping = piece.rigid_body.angular_damping = 0.0
    path = play(scene, range(8, 20), pieces)
    masses = [piece.rigid_body.mass for piece in pieces]
    centre_velocity = sum(m * velocity(path, piece.name, 14, scene) for m, piece in zip(masses, pieces)) / sum(masses)
    assert centre_velocity == pytest.approx([3.0, 0.0, 0.0], abs=0.02)
    for piece in pieces:
        spin = handoff.source_motions([piece], scene)[0].angular
        assert spin == pytest.approx([0.0, 0.0, 4.8], abs=0.05)


# -- re-cuts --------------------------------------------------------------------------


@pytest.mark.parametrize("slowed", [False, True])
def test_six_cuts_on_six_frames_carry_the_true_velocities(scene, slowed):
    scene.use_gravity = False
    source = box(scene, (0, 0, 3), size=2.0, name="Source")
    source.rigid_body.linear_damping = 0.0  # its pieces too: the velocities add up exactly
    if slowed:  # in a stay, as blade mode cuts
        scene.frame_set(9)
        slow_motion.begin_slow_motion(scene)
    newest, expected = source, np.zeros(3)
    normals = [(1, 0, 0), (0, 1, 0), (1, 1, 0), (-1, 0.5, 0), (0.3, -1, 0), (1, 0, 0.5)]
    for frame, normal in enumerate(normals, start=10):
        scene.frame_set(frame)
        normal = np.array(normal, dtype=float) / np.linalg.norm(normal)
        upper, lower = cut([newest], newest.matrix_world.translation, normal, separation_speed=2.0)
        m_up, m_low = upper.rigid_body.mass, lower.rigid_body.mass
        expected += normal * 2.0 * m_low / (m_up + m_low)  # the upper piece's share
        newest = upper
        assert handoff.launch_motion(newest, scene).linear == pytest.approx(expected, abs=1e-6)  # float32 masses
    last = scene.frame_current
    path = play(scene, range(last + 1, last + 12), [newest])
    measured = velocity(path, newest.name, last + 8, scene)
    norm = np.linalg.norm(expected)
    assert norm / 1.3 <= np.linalg.norm(measured) <= 1.3 * norm
    assert np.dot(measured, expected) / (np.linalg.norm(measured) * norm) > 0.99


# -- the timeline ---------------------------------------------------------------------


def test_the_timeline_shows_the_source_then_the_pieces(scene):
    source = box(scene, (0, 0, 5), name="Source")
    cut_frame = 9
    play(scene, range(1, cut_frame + 1), [])
    pieces = cut([source], source.matrix_world.translation, (1, 0, 0))
    for f, source_hidden in ((1, False), (cut_frame - 1, False), (cut_frame, True), (cut_frame + 5, True)):
        scene.frame_set(f)
        assert (source.hide_viewport, source.hide_render) == (source_hidden, source_hidden), f
        for piece in pieces:
            assert (piece.hide_viewport, piece.hide_render) == (not source_hidden, not source_hidden), f


def test_scrubbing_back_in_a_stay_then_cutting_gives_pieces_that_move(scene):
    ground(scene)
    source = box(scene, (0, 0, 6), name="Source")
    play(scene, range(1, 41), [])
    slow_motion.begin_slow_motion(scene)
    play(scene, range(41, 50), [])
    scene.frame_set(20)  # scrubbed back: Bullet still stands at frame 49
    pieces = cut([source], source.matrix_world.translation, (1, 0, 0), separation_speed=2.0)
    path = play(scene, range(20, 40), pieces)
    for piece in pieces:
        assert abs(path[piece.name][39][0]) > abs(path[piece.name][24][0]) + 0.05  # they part
        assert path[piece.name][39][2] < path[piece.name][24][2] - 0.5  # and fall
    replay = replay_from_start(scene, 39, pieces)
    assert largest_gap(path, replay) < 1e-3


def test_playback_that_wraps_during_a_stay_shows_the_pieces_moving_again(scene):
    ground(scene)
    scene.frame_end = scene.rigidbody_world.point_cache.frame_end = 60
    source = box(scene, (0, 0, 3), name="Source")
    play(scene, range(1, 21), [])
    slow_motion.begin_slow_motion(scene)
    pieces = cut([source], source.matrix_world.translation, (1, 0, 0), separation_speed=2.0)
    first = play(scene, range(20, 61), pieces)
    again = play(scene, range(1, 61), pieces)  # playback wrapped to the start
    assert largest_gap(first, again) < 1e-3
    scene.frame_set(40)
    assert all(not piece.hide_viewport and not piece.rigid_body.kinematic for piece in pieces)


def test_a_linked_duplicate_is_never_hidden_by_the_cut(scene):
    source = box(scene, (0, 0, 5), name="Source")
    source.keyframe_insert("hide_viewport", frame=1)
    twin = source.copy()  # a linked duplicate: same mesh, same action
    twin.name = "Twin"
    scene.collection.objects.link(twin)
    twin.location.x = 4.0
    assert twin.animation_data.action == source.animation_data.action
    play(scene, range(1, 9), [])
    cut([source], source.matrix_world.translation, (1, 0, 0))
    for f in (1, 8, 9, 20):
        scene.frame_set(f)
        assert not twin.hide_viewport and not twin.hide_render, f
    assert source.hide_viewport


@pytest.mark.parametrize("frame", [249, 250])
def test_a_cut_near_the_end_says_when_its_pieces_fall(scene, frame):
    source = box(scene, (0, 0, 2000), name="Source")
    scene.frame_set(frame)
    reports = []
    cut([source], source.matrix_world.translation, (1, 0, 0), reports)
    end = scene.rigidbody_world.point_cache.frame_end
    release = handoff.release_frame(frame)
    assert end >= release and any(str(end) in message for message in reports), reports
    assert any(f"frame {release}" in message and "scene's end" in message for message in reports), reports


def test_a_cut_before_the_end_says_nothing_of_it(scene):
    source = box(scene, (0, 0, 20), name="Source")
    play(scene, range(1, 21), [])
    reports = []
    cut([source], source.matrix_world.translation, (1, 0, 0), reports)
    assert not any("end" in message for message in reports), reports


def test_a_baked_cache_is_refused_with_a_message(scene):
    source = box(scene, (0, 0, 5), name="Source")
    with bpy.context.temp_override(scene=scene, point_cache=scene.rigidbody_world.point_cache):
        bpy.ops.ptcache.bake(bake=True)
    scene.frame_set(3)
    with pytest.raises(slicing.SliceError, match="baked"):
        slicing.slice_object(source, source.matrix_world.translation, (1, 0, 0))
    assert not source.hide_get() and all(obj.name in {"Source"} for obj in scene.objects)


def test_a_cut_on_the_first_frame_still_launches(scene):
    source = box(scene, (0, 0, 30), name="Source")
    source.rigid_body.linear_damping = 0.0
    scene.frame_set(1)
    pieces = cut([source], (0, 0, 30), (1, 0, 0), separation_speed=2.0)
    release = handoff.release_frame(1)
    path = play(scene, range(1, release + 4), pieces)
    relative = velocity(path, pieces[0].name, release + 2, scene) - velocity(path, pieces[1].name, release + 2, scene)
    assert relative[0] == pytest.approx(2.0, rel=1e-3)
    assert math.isfinite(path[pieces[0].name][release + 3][2])


def test_a_collision_shape_that_fails_falls_back_to_blenders_hull(scene, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("the hull did not close")

    monkeypatch.setattr(rigid_bodies.collision_shapes, "setup_collision", broken)
    piece = box(scene, (0, 0, 0), body=False)
    body = rigid_bodies.make_fragment_body(scene, piece, 2.0, rigid_bodies.RigidBodyOptions())
    assert body.collision_shape == "CONVEX_HULL" and body.mass == pytest.approx(2.0)


def test_shatter_at_any_frame_launches_its_pieces_the_same_way(scene):
    from blade_slice.cut.shatter import shatter_object

    ground(scene)
    source = box(scene, (0, 0, 12), name="Source")  # still falling on frame 30, 4.4 m up
    play(scene, range(1, 31), [])
    pieces = shatter_object(source, 6, seed=3)
    world = set(scene.rigidbody_world.collection.objects)
    assert len(pieces) >= 6 and all(piece in world and piece.rigid_body.kinematic for piece in pieces)
    path = play(scene, range(30, 70), pieces)
    for piece in pieces:  # they fall from where the cube was, and land on the ground
        assert path[piece.name][69][2] < path[piece.name][30][2] - 1.0
        assert path[piece.name][69][2] > 0.0
    replay = replay_from_start(scene, 69, pieces)
    assert largest_gap(path, replay) < 1e-3


def test_a_cut_in_a_scene_without_a_world_makes_one_that_simulates_from_the_cut():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    source = box(scene, (0, 0, 5), body=False, name="Plain")
    scene.frame_set(40)
    pieces = slicing.slice_object(source, (0, 0, 5), (1, 0, 0), separation_speed=2.0)
    assert scene.rigidbody_world is not None
    path = play(scene, range(41, 60), pieces)
    for piece in pieces:  # they part and fall from the cut on
        assert path[piece.name][59][2] < path[piece.name][41][2] - 0.5
    assert abs(path[pieces[0].name][59][0] - path[pieces[1].name][59][0]) > 0.5
