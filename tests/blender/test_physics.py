from types import SimpleNamespace

import pytest

bpy = pytest.importorskip("bpy")

from mathutils import Matrix, Vector  # noqa: E402

from blade_slice import physics  # noqa: E402

GRAVITY = 9.81


@pytest.fixture
def scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    physics.ensure_rigid_body_world(scene)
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
    return box(scene, (0, 0, -0.5), scale=(20, 20, 1), passive=True, name="Ground")


def options(collision_shape="CONVEX_HULL", density=None):
    """What the slice operator passes as `options` to `make_fragment_body`."""
    return SimpleNamespace(collision_shape=collision_shape, density=density)


def halves(scene, source, axis=Vector((1, 0, 0))):
    """Two half boxes where the halves of the unit box `source` are, split across its local `axis`."""
    matrix = source.matrix_world.copy()
    normal = (matrix.to_3x3().normalized() @ axis).normalized()
    squash = Matrix.Diagonal([0.5 if a else 1.0 for a in axis] + [1.0])
    pieces = []
    for side in (1, -1):
        piece = box(scene, (0, 0, 0), body=False, name=f"Piece{side:+d}")
        piece.matrix_world = Matrix.Translation(normal * 0.25 * side) @ matrix @ squash
        physics.make_fragment_body(scene, source, piece, 0.5, options(), source_volume=1.0)
        pieces.append(piece)
    return pieces, normal


def play(scene, frames, objects):
    """Step frame by frame and record each object's world location per frame."""
    path = {obj.name: {} for obj in objects}
    for f in frames:
        scene.frame_set(f)
        for obj in objects:
            path[obj.name][f] = obj.matrix_world.translation.copy()
    return path


def largest_gap(a, b):
    return max((a[name][f] - b[name][f]).length for name in a for f in a[name] if f in b.get(name, {}))


def test_world_is_made_once_with_its_collection():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    assert scene.rigidbody_world is None
    world = physics.ensure_rigid_body_world(scene)
    assert world.collection is not None
    collection = world.collection
    assert physics.ensure_rigid_body_world(scene).collection == collection
    assert len(bpy.data.collections) == 1


def test_settings_come_from_an_active_source(scene):
    source = box(scene, (0, 0, 0), size=2.0)
    body = source.rigid_body
    body.mass, body.friction, body.restitution = 16.0, 0.2, 0.7
    body.linear_damping, body.angular_damping = 0.3, 0.4
    body.collision_collections[3] = True
    settings = physics.settings_from_source(source, source_volume=8.0)
    assert settings.density == pytest.approx(2.0)
    assert physics.settings_from_source(source).density == pytest.approx(2.0)  # volume read from the mesh
    assert physics.settings_from_source(source, density=300.0).density == 300.0
    assert (settings.friction, settings.restitution) == pytest.approx((0.2, 0.7))
    assert (settings.linear_damping, settings.angular_damping) == pytest.approx((0.3, 0.4))
    assert settings.collision_collections[0] and settings.collision_collections[3]
    with pytest.raises(ValueError, match="volume"):
        physics.settings_from_source(source, source_volume=0.0)


def test_settings_without_an_active_source_use_the_preference(scene):
    plain = box(scene, (0, 0, 0), body=False)
    wall = box(scene, (5, 0, 0), passive=True)
    wall.rigid_body.mass = 50.0
    wall.rigid_body.friction = 0.9
    preference = physics.get_preferences().density
    assert physics.settings_from_source(plain).density == preference
    assert physics.settings_from_source(wall).density == preference
    assert physics.settings_from_source(wall).friction == pytest.approx(0.9)
    assert physics.settings_from_source(plain).friction == physics.RigidBodySettings().friction
    assert physics.settings_from_source(plain, density=600.0).density == 600.0


@pytest.mark.parametrize(
    "change, message",
    [
        ({"collision_shape": "BOX"}, "collision_shape"),
        ({"density": 0.0}, "density"),
        ({"collision_collections": (False,) * 19 + (True,)}, "collision collection"),
    ],
)
def test_bad_settings_are_refused(change, message):
    with pytest.raises(ValueError, match=message):
        physics.RigidBodySettings(**change)


@pytest.mark.parametrize("shape", physics.COLLISION_SHAPES)
def test_a_fragment_body_weighs_density_times_volume(scene, shape):
    piece = box(scene, (0, 0, 0), body=False)
    source = box(scene, (0, 0, 3))
    body = physics.make_fragment_body(scene, source, piece, 0.25, options(shape, density=700.0))
    assert piece.name in scene.rigidbody_world.collection.objects
    assert (body.type, body.collision_shape, body.kinematic) == ("ACTIVE", shape, False)
    assert body.mass == pytest.approx(175.0)


def test_fragment_bodies_need_a_mesh_and_a_volume(scene):
    empty = bpy.data.objects.new("Empty", None)
    scene.collection.objects.link(empty)
    source = box(scene, (0, 0, 3))
    with pytest.raises(ValueError, match="meshes"):
        physics.make_fragment_body(scene, source, empty, 1.0, options())
    with pytest.raises(ValueError, match="volume"):
        physics.make_fragment_body(scene, source, box(scene, (0, 0, 0), body=False), -1.0, options())


def test_shattered_pieces_can_start_asleep(scene):
    body = physics.make_fragment_body(scene, box(scene, (0, 0, 3)), box(scene, (0, 0, 0), body=False), 1.0,
                                      options(), start_deactivated=True)
    assert body.use_start_deactivated and body.use_deactivation


@pytest.mark.parametrize("time_scale", [1.0, 0.25])
def test_halves_separate_at_the_asked_speed_and_fall(scene, time_scale):
    scene.rigidbody_world.time_scale = time_scale
    source = box(scene, (0, 0, 20), name="Source")
    cut, speed = 6, 2.0
    play(scene, range(1, cut + 1), [source])
    pieces, normal = halves(scene, source)
    assert abs(normal.z) < 1e-6  # horizontal: gravity does not enter the separation
    physics.separate(scene, source, [(pieces[0], 1.0), (pieces[1], -1.0)], normal, speed)
    release = cut + physics.DEFAULT_KINEMATIC_FRAMES
    path = play(scene, range(cut + 1, release + 4), pieces)
    step = physics.frame_time(scene) * time_scale
    a, b = (path[p.name] for p in pieces)
    gaps = [(a[f] - b[f]).dot(normal) for f in range(release, release + 4)]
    relative_speed = (gaps[-1] - gaps[0]) / (3 * step)
    assert relative_speed == pytest.approx(2 * speed, rel=0.2)
    # slow motion looks slow: the gap grows by speed x frame time x time scale per frame
    assert gaps[1] - gaps[0] == pytest.approx(2 * speed * step, rel=0.2)
    z = [a[f].z for f in range(release, release + 4)]
    accelerations = [(z[i + 2] - 2 * z[i + 1] + z[i]) / step**2 for i in range(2)]
    assert accelerations == pytest.approx([-GRAVITY, -GRAVITY], rel=0.15)


@pytest.mark.parametrize("rotation_mode", ["XYZ", "ZXY", "QUATERNION", "AXIS_ANGLE"])
def test_measured_velocity_is_in_simulation_time(scene, rotation_mode):
    scene.rigidbody_world.time_scale = 0.5
    scene.use_gravity = False
    thrown = box(scene, (0, 0, 0))
    thrown.rotation_mode = rotation_mode
    physics.launch(thrown, scene, 1, Vector((1.5, -2.0, 0.5)), Vector((0.0, 0.0, 3.0)))
    linear, angular = physics.measure_velocity(thrown, scene, 12)
    assert scene.frame_current == 12
    assert tuple(linear) == pytest.approx((1.5, -2.0, 0.5), rel=0.03)
    assert tuple(angular) == pytest.approx((0.0, 0.0, 3.0), rel=0.03, abs=0.02)


def test_momentum_is_kept_through_a_cut(scene):
    def thrown_source():
        source = box(scene, (0, 0, 2), name="Source")
        physics.launch(source, scene, 1, Vector((3.0, 0.0, 4.0)), Vector((0.0, 0.0, 2.0)))
        return source

    source = thrown_source()
    cut, end = 8, 20
    uncut = play(scene, range(1, end + 1), [source])["Source"]
    spin = physics.measure_velocity(source, scene, end)[1]

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    physics.ensure_rigid_body_world(scene)
    source = thrown_source()
    play(scene, range(1, cut + 1), [source])
    pieces, normal = halves(scene, source)
    physics.separate(scene, source, [(pieces[0], 1.0), (pieces[1], -1.0)], normal, 1.0)
    path = play(scene, range(cut + 1, end + 1), pieces)
    for f in range(cut + 4, end + 1):
        centre = (path[pieces[0].name][f] + path[pieces[1].name][f]) / 2
        assert (centre - uncut[f]).length < 0.05, f
    spread = (path[pieces[0].name][end] - path[pieces[1].name][end]).length
    assert spread > 0.5 + 2 * 1.0 * (end - cut - 2) * physics.frame_time(scene) * 0.8
    for piece in pieces:
        piece_spin = physics.measure_velocity(piece, scene, end)[1]
        assert tuple(piece_spin) == pytest.approx(tuple(spin), rel=0.1, abs=0.05)


def test_pieces_come_to_rest_on_the_ground(scene):
    ground(scene)
    source = box(scene, (0, 0, 0.5), name="Source")
    cut, end = 6, 54
    play(scene, range(1, cut + 1), [source])
    pieces, normal = halves(scene, source)
    physics.separate(scene, source, [(pieces[0], 1.0), (pieces[1], -1.0)], normal, 0.5)
    path = play(scene, range(cut + 1, end + 1), pieces)
    for piece in pieces:
        last, before = path[piece.name][end], path[piece.name][end - 1]
        assert (last - before).length / physics.frame_time(scene) < 0.05
        assert 0.45 < last.z < 0.55
        assert abs(last.x) < 1.5 and abs(last.y) < 0.1


def thrown_scene():
    """Ground, a box thrown with a box leaning on it and a bystander it never reaches."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    physics.ensure_rigid_body_world(scene)
    ground(scene)
    bystander = box(scene, (3, 0, 0.5), name="Bystander")
    source = box(scene, (0, 0, 0.5), name="Source")
    rider = box(scene, (0, 0, 1.5), size=0.8, name="Rider")
    physics.launch(source, scene, 1, Vector((3.0, 0.0, 0.0)), Vector((0.0, 0.0, 2.0)))
    return scene, source, [bystander, rider, source]


def test_a_cut_replays_the_same_and_leaves_other_paths_alone():
    cut, end = 15, 40
    scene, source, others = thrown_scene()
    uncut = play(scene, range(1, end + 1), others)

    scene, source, others = thrown_scene()
    play(scene, range(1, end + 1), others)  # a first playback fills the cache,
    scene.frame_set(1)
    live = play(scene, range(1, cut + 1), others)  # the second reads it: Bullet is still at `end`
    pieces, normal = halves(scene, source)
    physics.separate(scene, source, [(pieces[0], 1.0), (pieces[1], -1.0)], normal, 1.0)
    after = play(scene, range(cut + 1, end + 1), others + pieces)
    for name, frames in after.items():
        live.setdefault(name, {}).update(frames)

    before_cut = {obj.name: {f: uncut[obj.name][f] for f in range(1, cut + 1)} for obj in others}
    assert largest_gap(before_cut, live) == 0.0
    assert largest_gap({"Bystander": uncut["Bystander"]}, live) == 0.0
    frozen = [live["Source"][f] for f in range(cut, end + 1)]
    assert max((p - frozen[0]).length for p in frozen) < 1e-6

    scene.frame_set(1)
    replay = play(scene, range(1, end + 1), others + pieces)
    assert largest_gap(live, replay) < 1e-5


def test_the_timeline_shows_the_source_then_the_pieces(scene):
    source = box(scene, (0, 0, 5), name="Source")
    cut = 9
    play(scene, range(1, cut + 1), [source])
    pieces, normal = halves(scene, source)
    physics.separate(scene, source, [(pieces[0], 1.0), (pieces[1], -1.0)], normal, 1.0)
    for f, source_hidden in ((1, False), (cut - 1, False), (cut, True), (cut + 5, True)):
        scene.frame_set(f)
        assert (source.hide_viewport, source.hide_render) == (source_hidden, source_hidden), f
        for piece in pieces:
            assert (piece.hide_viewport, piece.hide_render) == (not source_hidden, not source_hidden), f


def test_pieces_without_physics_are_only_shown(scene):
    source = box(scene, (0, 0, 5), name="Source")
    piece = box(scene, (0, 0, 5), body=False, name="Piece")
    scene.frame_set(4)
    physics.separate(scene, source, [(piece, 1.0)], Vector((1.0, 0.0, 0.0)), 1.0)
    scene.frame_set(3)
    assert not source.hide_render and piece.hide_render
    scene.frame_set(4)
    assert source.hide_render and not piece.hide_render
    assert piece.rigid_body is None


def test_the_ghost_collection_must_be_free(scene):
    source = box(scene, (0, 0, 5), name="Source")
    other = box(scene, (3, 0, 5), name="Other")
    other.rigid_body.collision_collections[physics.GHOST_COLLECTION] = True
    piece = box(scene, (0, 0, 5), body=False, name="Piece")
    physics.make_fragment_body(scene, source, piece, 1.0, options())
    with pytest.raises(ValueError, match="Other"):
        physics.key_takeover(source, [piece], scene, 4)


def test_launch_refuses_what_it_cannot_launch(scene):
    plain = box(scene, (0, 0, 0), body=False)
    with pytest.raises(ValueError, match="no rigid body"):
        physics.launch(plain, scene, 5, Vector(), Vector())
    body = box(scene, (0, 0, 0))
    with pytest.raises(ValueError, match="at least 2"):
        physics.launch(body, scene, 5, Vector(), Vector(), kinematic_frames=1)
    end = scene.rigidbody_world.point_cache.frame_end
    with pytest.raises(ValueError, match="last frame"):
        physics.launch(body, scene, end - 1, Vector(), Vector())
    body.delta_location = (0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="delta"):
        physics.launch(body, scene, 5, Vector(), Vector())
