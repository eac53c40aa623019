"""Collision shapes of pieces: reduced hulls, compounds of convex parts, and the helpers that hold them.

Every test simulates: a ball dropped into a channel, boxes and a big half
sphere resting on the ground, a compound handed off by kinematic keys, a
ghost compound that nothing touches, a compound added mid-simulation.
"""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import bmesh  # noqa: E402  (exists once bpy is loaded)

from blade_slice.core import slice_mesh  # noqa: E402
from blade_slice.core.mesh import convex  # noqa: E402
from blade_slice.core.mesh.convex import MAX_HULL_POINTS  # noqa: E402
from blade_slice.core.mesh.mass import volume_and_center  # noqa: E402
from blade_slice.core.mesh.mesh_data import MeshData  # noqa: E402
from blade_slice.cut.slicing import slice_object  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402
from blade_slice.physics import collision_shapes  # noqa: E402
from blade_slice.physics.collision_shapes import HELPER_KEY, setup_collision  # noqa: E402
from tests.support import primitives, quickhull  # noqa: E402

BALL_RADIUS = 0.15
FLOOR_TOP = 0.3  # the channel's floor, from the ground
ARM_TOP = 1.0
GHOST_COLLECTION = 19


@pytest.fixture
def scene():
    return ground_scene()


def ground_scene():
    """A fresh scene with a rigid body world and a passive ground whose top is z = 0."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.rigidbody.world_add()
    scene.rigidbody_world.collection = bpy.data.collections.new("RigidBodyWorld")
    scene.rigidbody_world.point_cache.frame_end = 400
    ground = new_object(scene, "Ground", primitives.cube(2.0), (0.0, 0.0, -0.5))
    ground.scale = (30.0, 30.0, 0.5)
    add_body(scene, ground, "PASSIVE").collision_shape = "BOX"
    return scene


def new_object(scene, name: str, data: MeshData, location) -> bpy.types.Object:
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(data.num_vertices)
    mesh.vertices.foreach_set("co", data.positions.astype(np.float32).reshape(-1))
    mesh.loops.add(data.num_corners)
    mesh.loops.foreach_set("vertex_index", data.corner_verts.astype(np.int32))
    mesh.polygons.add(data.num_faces)
    mesh.polygons.foreach_set("loop_start", data.face_offsets[:-1].astype(np.int32))
    mesh.update(calc_edges=True)
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    obj.location = location
    return obj


def add_body(scene, obj, kind: str = "ACTIVE") -> bpy.types.RigidBodyObject:
    bpy.context.view_layer.update()  # placed before Blender reads it, also mid-simulation
    scene.rigidbody_world.collection.objects.link(obj)
    obj.rigid_body.type = kind
    return obj.rigid_body


def centered(data: MeshData) -> tuple[MeshData, np.ndarray]:
    """The mesh moved so its centre of mass is the origin, as pieces are, and that centre."""
    _volume, center = volume_and_center(data)
    return MeshData(data.positions - center, data.corner_verts, data.face_offsets), center


def channel() -> MeshData:
    """A U channel along Y standing on z = 0: floor FLOOR_TOP thick, arms up to ARM_TOP, gap 1.4 wide."""
    profile = np.array(
        [
            [-1, 0],
            [1, 0],
            [1, ARM_TOP],
            [0.7, ARM_TOP],
            [0.7, FLOOR_TOP],
            [-0.7, FLOOR_TOP],
            [-0.7, ARM_TOP],
            [-1, ARM_TOP],
        ],
        float,
    )
    prism = primitives.prism(profile, 1.0)  # profile in XY, extruded along Z
    positions = prism.positions[:, [0, 2, 1]] * [1.0, -1.0, 1.0]  # profile into XZ, still outward-facing
    return MeshData(positions, prism.corner_verts, prism.face_offsets)


def channel_piece(scene, shape: str, scale=(1.0, 1.0, 1.0)):
    data, center = centered(channel())
    piece = new_object(scene, "Channel", data, center * np.asarray(scale))
    piece.scale = scale
    add_body(scene, piece).mass = 10.0
    return piece, setup_collision(scene, piece, data, shape)


def ball(scene, height: float = 2.0, scale: float = 1.0) -> bpy.types.Object:
    obj = new_object(scene, "Ball", primitives.uv_sphere(16, 8, radius=BALL_RADIUS * scale), (0.0, 0.0, height))
    body = add_body(scene, obj)
    body.collision_shape = "SPHERE"
    body.mass = 0.5
    return obj


def play(scene, first: int, last: int, objects) -> dict[str, np.ndarray]:
    """Step frame by frame; each object's world location per frame."""
    path = {obj.name: [] for obj in objects}
    for frame in range(first, last + 1):
        scene.frame_set(frame)
        for obj in objects:
            path[obj.name].append(np.array(obj.matrix_world.translation))
    return {name: np.array(points) for name, points in path.items()}


def lowest_point(obj, data: MeshData) -> float:
    matrix = np.array(obj.matrix_world)
    return float((data.positions @ matrix[:3, :3].T + matrix[:3, 3])[:, 2].min())


# -- concave pieces ------------------------------------------------------------


@pytest.mark.parametrize("time_scale, frames", [(1.0, 60), (0.1, 400)])
def test_ball_reaches_the_floor_of_a_channel_with_auto(scene, time_scale, frames):
    scene.rigidbody_world.time_scale = time_scale
    piece, helpers = channel_piece(scene, "AUTO")
    assert len(helpers) >= 3
    assert piece.rigid_body.collision_shape == "COMPOUND"
    dropped = ball(scene)
    path = play(scene, 1, frames, [dropped, piece])
    assert path["Ball"][-1][2] == pytest.approx(FLOOR_TOP + BALL_RADIUS, abs=0.005)
    assert np.abs(path["Channel"] - path["Channel"][0]).max() < 1e-3  # the channel stays put


def test_convex_hull_shape_stops_the_ball_on_the_arms(scene):
    piece, helpers = channel_piece(scene, "CONVEX_HULL")
    assert helpers == []  # 16 vertices: Blender's own hull is as cheap
    assert piece.rigid_body.collision_shape == "CONVEX_HULL"
    dropped = ball(scene)
    path = play(scene, 1, 60, [dropped])
    assert path["Ball"][-1][2] == pytest.approx(ARM_TOP + BALL_RADIUS, abs=0.005)


def test_compound_made_mid_simulation_collides_at_once(scene):
    dropped = ball(scene, height=4.0)
    play(scene, 1, 10, [dropped])
    piece, helpers = channel_piece(scene, "AUTO")
    path = play(scene, 11, 70, [dropped, piece])
    assert len(helpers) >= 3
    assert path["Ball"][-1][2] == pytest.approx(FLOOR_TOP + BALL_RADIUS, abs=0.005)
    assert np.abs(path["Channel"] - path["Channel"][0]).max() < 1e-3


@pytest.mark.parametrize("scale", [(2.0, 2.0, 2.0), (0.05, 0.05, 0.05), (1.5, 1.0, 0.6)])
def test_scaled_compound_scales_its_parts_exactly(scene, scale):
    piece, _helpers = channel_piece(scene, "AUTO", scale=scale)
    radius = min(scale)
    dropped = ball(scene, height=2.2 * max(scale), scale=radius)
    path = play(scene, 1, 90, [dropped, piece])
    assert path["Ball"][-1][2] == pytest.approx(scale[2] * FLOOR_TOP + radius * BALL_RADIUS, abs=0.001)
    assert np.abs(path["Channel"] - path["Channel"][0]).max() < 1e-3


@pytest.mark.parametrize("together", [False, True], ids=["one by one", "placed together"])
def test_compounds_made_mid_simulation_are_placed_in_every_run(together):
    # Blender does not order a compound child's transform before the step: unplaced, it lands at the origin.
    data, center = centered(channel())
    for _run in range(4):
        scene = ground_scene()
        balls = [ball(scene, height=4.0) for _ in range(3)]
        for k, dropped in enumerate(balls):
            dropped.location.x = 3.0 * k
        play(scene, 1, 10, balls)
        pieces = []
        for k in range(3):
            piece = new_object(scene, "Channel", data, center + [3.0 * k, 0.0, 0.0])
            add_body(scene, piece).mass = 10.0
            assert len(setup_collision(scene, piece, data, "AUTO", place=not together)) >= 3
            pieces.append(piece)
        if together:
            collision_shapes.place_helpers(scene)
        path = play(scene, 11, 40, balls + pieces)
        for dropped, piece in zip(balls, pieces):
            assert path[dropped.name][-1][2] == pytest.approx(FLOOR_TOP + BALL_RADIUS, abs=0.005)
            assert np.abs(path[piece.name] - path[piece.name][0]).max() < 1e-3


def test_helpers_live_only_in_the_world_out_of_every_view(scene):
    piece, helpers = channel_piece(scene, "AUTO")
    world = scene.rigidbody_world.collection
    assert world not in scene.collection.children_recursive  # no row in the outliner's View Layer
    assert not [o for o in scene.collection.all_objects if collision_shapes.is_collision_helper(o)]
    assert sorted(h.name for h in helpers) == [f"Channel.hull.{n:02d}" for n in range(1, len(helpers) + 1)]
    for helper in helpers:
        assert helper.parent is piece
        assert helper[HELPER_KEY] == piece.name
        assert list(helper.users_collection) == [world]
        assert collision_shapes.is_collision_helper(helper)
        assert helper.name not in bpy.context.view_layer.objects  # yet the ball tests above collide with it
        assert helper.hide_render and helper.hide_select
        assert not helper.visible_get()
        assert len(helper.data.polygons) == 0 and len(helper.data.edges) == 0
        assert 4 <= len(helper.data.vertices) <= MAX_HULL_POINTS
        np.testing.assert_allclose(np.array(helper.matrix_world), np.array(piece.matrix_world), atol=1e-6)
    assert set(collision_shapes.collision_helpers(piece)) == set(helpers)
    assert not collision_shapes.is_collision_helper(piece)


# -- the hand-off and ghosts ---------------------------------------------------


def test_compound_takes_the_keyed_kinematic_velocity(scene):
    piece, _helpers = channel_piece(scene, "AUTO")
    start = np.array(piece.location)
    step = 0.1  # m per frame: 2.4 m/s at 24 fps
    # Two moving kinematic steps: released after one step from the cache's start, a body may not move at all.
    for frame in (1, 2, 3, 4):
        piece.location = start + [step * (frame - 1), 0.0, 3.0]
        piece.keyframe_insert("location", frame=frame)
        piece.rigid_body.kinematic = frame <= 3
        piece.rigid_body.keyframe_insert("kinematic", frame=frame)
    path = play(scene, 1, 6, [piece])
    speed = np.diff(path["Channel"][:, 0]) * scene.render.fps
    assert speed[3] == pytest.approx(step * scene.render.fps, rel=0.005)  # the first free step


def test_ghost_compound_touches_nothing_until_it_is_switched_in_play(scene):
    piece, _helpers = channel_piece(scene, "AUTO")
    body = piece.rigid_body
    body.kinematic = True  # a ghost stands still where it will appear
    for frame, ghost in ((1, True), (30, False)):
        body.collision_collections = [i == GHOST_COLLECTION if ghost else i == 0 for i in range(20)]
        for i in (0, GHOST_COLLECTION):
            body.keyframe_insert("collision_collections", index=i, frame=frame)
    dropped = ball(scene, height=1.5)
    dropped.location.x = 0.85  # above the right arm
    falls_through = ball(scene, height=10.0)
    falls_through.location.x = -0.85  # reaches the arm after frame 30
    path = play(scene, 1, 70, [dropped, falls_through])
    assert path["Ball"][28][2] == pytest.approx(BALL_RADIUS, abs=0.005)  # through the ghost onto the ground
    assert path[falls_through.name][-1][2] == pytest.approx(ARM_TOP + BALL_RADIUS, abs=0.005)


def test_replay_repeats_the_compound_run_exactly(scene):
    piece, _helpers = channel_piece(scene, "AUTO")
    dropped = ball(scene)
    dropped.location.x = 0.2
    first = play(scene, 1, 50, [dropped, piece])
    again = play(scene, 1, 50, [dropped, piece])
    for name in first:
        assert np.array_equal(first[name], again[name])


def test_compound_survives_save_and_reload(scene, tmp_path):
    channel_piece(scene, "AUTO")
    ball(scene)
    path = str(tmp_path / "compound.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    loaded = bpy.context.scene
    piece = bpy.data.objects["Channel"]
    assert len(collision_shapes.collision_helpers(piece)) >= 3
    final = play(loaded, 1, 60, [bpy.data.objects["Ball"]])
    assert final["Ball"][-1][2] == pytest.approx(FLOOR_TOP + BALL_RADIUS, abs=0.005)


# -- convex and big pieces -----------------------------------------------------


def dense_box(size: float = 0.4, per_side: int = 140) -> MeshData:
    """A box whose sides carry many vertices (1,120 in all), so its reduced hull goes into a helper."""
    t = np.linspace(-0.5, 0.5, per_side, endpoint=False)
    side = np.column_stack([t, np.full(per_side, -0.5)])
    square = np.concatenate([side, side[:, ::-1] * [-1, 1], -side, side[:, ::-1] * [1, -1]])
    return primitives.prism(size * square, size)


@pytest.mark.parametrize("time_scale", [1.0, 0.1])
@pytest.mark.parametrize(
    "make, helper_count", [(lambda: primitives.cube(0.4), 0), (dense_box, 1)], ids=["box", "dense box"]
)
def test_box_piece_rests_on_the_ground_without_jitter(scene, time_scale, make, helper_count):
    data, _center = centered(make())
    piece = new_object(scene, "Box", data, (0.0, 0.0, 0.25))
    add_body(scene, piece).mass = 10.0
    scene.rigidbody_world.time_scale = time_scale
    assert len(setup_collision(scene, piece, data, "AUTO")) == helper_count
    assert piece.rigid_body.collision_shape == ("COMPOUND" if helper_count else "CONVEX_HULL")
    heights = [lowest_point(piece, data) for _ in play_frames(scene, 1, 300)]
    assert abs(heights[-1]) < 0.002
    assert np.ptp(heights[-50:]) < 1e-4
    assert max(heights) <= 0.05 + 1e-6  # never above where it was dropped from


def test_a_tilted_box_piece_lands_on_its_corner_without_sinking(scene):
    # Blender's embedded 4 cm margin rounds a hull's edges: this box's corner went 23 mm into the ground.
    data, _center = centered(primitives.cube(0.5))
    piece = new_object(scene, "Box", data, (0.0, 0.0, 1.0))
    piece.rotation_euler = (0.3, 0.5, 0.0)
    add_body(scene, piece).mass = 5.0
    assert setup_collision(scene, piece, data, "AUTO") == []
    assert piece.rigid_body.use_margin and piece.rigid_body.collision_margin == 0.0
    heights = [lowest_point(piece, data) for _ in play_frames(scene, 1, 60)]
    assert min(heights) > -0.002
    assert abs(heights[-1]) < 0.001


def test_a_margin_the_artist_set_is_kept(scene):
    data, _center = centered(primitives.cube(0.5))
    piece = new_object(scene, "Box", data, (0.0, 0.0, 1.0))
    body = add_body(scene, piece)
    body.use_margin, body.collision_margin = True, 0.01
    setup_collision(scene, piece, data, "AUTO")
    assert body.use_margin and body.collision_margin == pytest.approx(0.01)


def play_frames(scene, first: int, last: int):
    for frame in range(first, last + 1):
        scene.frame_set(frame)
        yield frame


def test_big_half_sphere_gets_a_hull_of_a_few_hundred_points(scene):
    sphere = primitives.uv_sphere(574, 576, triangulate=True)
    data, center = centered(slice_mesh(sphere, (0.0, 0.0, 0.0), (0.3, 0.1, 1.0)).lower)
    assert data.num_faces > 330_000
    piece = new_object(scene, "Half", data, (0.0, 0.0, 2.0))
    add_body(scene, piece).mass = 10.0
    helpers = setup_collision(scene, piece, data, "AUTO")
    assert len(helpers) == 1
    # The corners of the reduced hull's faces pushed out: at most 2 per face, 2 faces per point.
    assert len(helpers[0].data.vertices) <= 4 * MAX_HULL_POINTS
    # With a compound Bullet never reads the piece's own 166k vertices.
    assert piece.rigid_body.collision_shape == "COMPOUND"
    heights = np.array([lowest_point(piece, data) for _ in play_frames(scene, 1, 120)])
    # It rocks on its round side. Its hull holds every vertex (an inscribed one sank 6 mm), and lies outside
    # the side by less than the reduced hull's sagitta.
    assert ((-0.001 < heights[-20:]) & (heights[-20:] < 0.006)).all()


@pytest.mark.parametrize("seed", range(4))
def test_a_helper_as_written_holds_every_vertex_of_its_piece(scene, seed):
    # The 10k prop's halves as a cut writes them (float32, centred), with Blender's hull and the helper's float32
    # corners: every vertex inside (faces pushed by less than the push floor stay: a float32 cap's rounding), the
    # cap kept as a face, one hull for the test and the shape.
    rng = np.random.default_rng(seed)
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    point = rng.normal(size=3) * 0.2
    sphere = primitives.uv_sphere(72, 70, triangulate=True)
    for side, half in ((1.0, slice_mesh(sphere, point, normal).upper), (-1.0, slice_mesh(sphere, point, normal).lower)):
        data, center = centered(MeshData(half.positions.astype(np.float32), half.corner_verts, half.face_offsets))
        data = MeshData(data.positions.astype(np.float32), data.corner_verts, data.face_offsets)
        assert data.num_vertices > collision_shapes.DIRECT_HULL_VERTICES  # it gets a helper: the test can fail
        piece = new_object(scene, "Half", data, center)
        add_body(scene, piece)
        helpers = setup_collision(scene, piece, data, "AUTO")
        assert len(helpers) == 1 and piece[collision_shapes.CONVEX_KEY]
        corners = np.array([v.co for v in helpers[0].data.vertices], np.float64)
        vertices = data.positions.astype(np.float64)
        size = float(np.ptp(vertices, axis=0).max())
        assert quickhull.convex_hull(corners).signed_distances(vertices).max() <= convex._PUSH_FLOOR * size
        cap = -side * normal  # outward at the cap: the upper half lies above the plane
        assert ((corners - (point - center)) @ cap).max() <= 1e-5 * size  # no corner beyond the cap
        volume = volume_and_center(data)[0]
        assert 1.0 < quickhull.hull_volume(corners) / abs(volume) < 1.02


def helper_mesh(piece) -> tuple[MeshData, int]:
    """The piece's one helper's corners and face count, in the piece's space."""
    (helper,) = collision_shapes.collision_helpers(piece)
    assert not helper.data.validate(verbose=True)  # nothing to fix on what a cut wrote
    corners = np.empty(len(helper.data.vertices) * 3, np.float32)
    helper.data.vertices.foreach_get("co", corners)
    return corners.reshape(-1, 3).astype(np.float64), len(helper.data.polygons)


def own_geometry(piece) -> np.ndarray:
    points = np.empty(len(piece.data.vertices) * 3, np.float32)
    piece.data.vertices.foreach_get("co", points)
    return points.reshape(-1, 3).astype(np.float64)


def assert_holds(corners: np.ndarray, piece) -> float:
    """The helper's hull holds every vertex of the piece; gives its volume over the piece's."""
    vertices = own_geometry(piece)
    size = float(np.ptp(vertices, axis=0).max())
    assert quickhull.convex_hull(corners).signed_distances(vertices).max() <= convex._PUSH_FLOOR * size
    data = mesh_io.read_fragment_geometry(piece)
    return quickhull.hull_volume(corners) / abs(volume_and_center(data)[0])


def larger(pieces):
    return max(pieces, key=lambda piece: len(piece.data.vertices))


def test_pieces_of_a_piece_with_a_helper_take_their_hulls_from_its_hull_cut_after_cut(scene):
    prop = new_object(scene, "Prop", primitives.uv_sphere(128, 96, triangulate=True), (0.0, 0.0, 3.0))
    first = slice_object(prop, (0.1, 0.0, 3.0), (1.0, 0.0, 0.0), physics=True)
    source = larger(first)
    corners, faces = helper_mesh(source)
    assert faces == 0  # its own enclosing hull, which has no faces
    for normal in ((0.2, 0.3, 1.0), (0.9, -0.3, 0.2)):
        pieces = slice_object(source, tuple(source.matrix_world.translation), normal, physics=True)
        assert len(pieces) == 2
        for piece in pieces:
            assert len(piece.data.vertices) > collision_shapes.DIRECT_HULL_VERTICES  # it needs a helper
            corners, faces = helper_mesh(piece)
            assert faces > 0  # handed down: its faces are kept for the next cut
            assert 1.0 < assert_holds(corners, piece) < 1.0 + convex.INHERITED_FIT
            assert piece.rigid_body.collision_shape == "COMPOUND"
        source = larger(pieces)
    # A helper whose faces were edited (some deleted: no longer closed) hands nothing down; its pieces build their own.
    (helper,) = collision_shapes.collision_helpers(source)
    edited = bmesh.new()
    edited.from_mesh(helper.data)
    bmesh.ops.delete(edited, geom=edited.faces[:5], context="FACES_ONLY")
    edited.to_mesh(helper.data)
    edited.free()
    pieces = slice_object(source, tuple(source.matrix_world.translation), (0.3, 1.0, 0.1), physics=True)
    for piece in pieces:
        if len(piece.data.vertices) > collision_shapes.DIRECT_HULL_VERTICES:
            corners, faces = helper_mesh(piece)
            assert faces == 0 and assert_holds(corners, piece) < 1.02
    for frame in range(scene.frame_current, scene.frame_current + 40):
        scene.frame_set(frame)
    assert min(lowest_point(p, mesh_io.read_fragment_geometry(p)) for p in pieces) > -0.005  # on the ground


def test_a_piece_whose_helper_no_longer_matches_it_gives_its_pieces_hulls_of_their_own(scene):
    prop = new_object(scene, "Prop", primitives.uv_sphere(72, 70, triangulate=True), (0.0, 0.0, 3.0))
    source = larger(slice_object(prop, (0.1, 0.0, 3.0), (1.0, 0.0, 0.0), physics=True))
    (helper,) = collision_shapes.collision_helpers(source)
    corners, _ = helper_mesh(source)
    helper.data.vertices.foreach_set("co", (corners * 0.8).astype(np.float32).reshape(-1))  # an artist's edit
    for piece in slice_object(source, tuple(source.matrix_world.translation), (0.2, 0.3, 1.0), physics=True):
        corners, faces = helper_mesh(piece)
        assert faces == 0  # built afresh from the piece's own vertices
        assert assert_holds(corners, piece) < 1.02


def test_convex_hull_shape_of_a_big_piece_uses_one_helper(scene):
    data, _center = centered(primitives.uv_sphere(64, 32, radius=0.5))
    piece = new_object(scene, "Ball piece", data, (0.0, 0.0, 1.0))
    add_body(scene, piece)
    helpers = setup_collision(scene, piece, data, "CONVEX_HULL")
    assert len(helpers) == 1 and piece.rigid_body.collision_shape == "COMPOUND"
    heights = [lowest_point(piece, data) for _ in play_frames(scene, 1, 60)]
    # Its hull holds every vertex: it rests on it, lifted by at most the reduced hull's sagitta (2.4 % of 0.5 m).
    assert -0.001 < heights[-1] < 0.012


def test_a_concave_piece_gets_at_most_eight_helpers_and_covers_its_hole(scene):
    data, _center = centered(primitives.torus(64, 32, 1.0, 0.3))
    piece = new_object(scene, "Ring", data, (0.0, 0.0, 1.0))
    add_body(scene, piece)
    helpers = setup_collision(scene, piece, data, "AUTO")
    assert 3 <= len(helpers) <= collision_shapes.MAX_HELPERS == 8
    assert not piece[collision_shapes.CONVEX_KEY]
    dropped = ball(scene, height=3.0)  # through the hole, which a single hull would close
    path = play(scene, 1, 60, [dropped])
    assert path["Ball"][-1][2] == pytest.approx(BALL_RADIUS, abs=0.005)


def test_a_piece_known_convex_is_not_tested_again(scene):
    piece, helpers = channel_piece(scene, "AUTO")
    assert len(helpers) >= 3 and not piece[collision_shapes.CONVEX_KEY]
    box, _ = centered(dense_box())
    cube_piece = new_object(scene, "Box", box, (3.0, 0.0, 1.0))
    add_body(scene, cube_piece)
    assert len(setup_collision(scene, cube_piece, box, "AUTO")) == 1
    assert cube_piece[collision_shapes.CONVEX_KEY]
    # A piece cut from a convex one inherits the key with its custom properties: one hull, even for a channel.
    piece[collision_shapes.CONVEX_KEY] = True
    data, _center = centered(channel())
    assert len(setup_collision(scene, piece, data, "AUTO")) == 0  # 8 vertices: Blender's own hull of its mesh
    assert piece.rigid_body.collision_shape == "CONVEX_HULL"


def test_flat_points_never_make_a_helper(scene):
    sheet = primitives.open_grid(40, 40, 1.0)
    data, _center = centered(sheet)
    assert data.num_vertices > collision_shapes.DIRECT_HULL_VERTICES
    piece = new_object(scene, "Sheet", data, (0.0, 0.0, 0.5))
    add_body(scene, piece)
    for shape in collision_shapes.SHAPES:
        assert setup_collision(scene, piece, data, shape) == []
        assert piece.rigid_body.collision_shape == "CONVEX_HULL"  # Blender's own, from the sheet's vertices
    assert not [o for o in bpy.data.objects if collision_shapes.is_collision_helper(o)]


# -- helpers' life -------------------------------------------------------------


def test_helpers_are_removed_with_their_meshes_and_replaced_on_setup(scene):
    piece, helpers = channel_piece(scene, "AUTO")
    mesh_names = {h.data.name for h in helpers}
    data, _center = centered(channel())
    again = setup_collision(scene, piece, data, "AUTO")
    assert len(again) == len(helpers)
    assert len([o for o in bpy.data.objects if collision_shapes.is_collision_helper(o)]) == len(again)
    collision_shapes.remove_collision_helpers(piece)
    assert not [o for o in bpy.data.objects if collision_shapes.is_collision_helper(o)]
    assert not mesh_names & {m.name for m in bpy.data.meshes if m.users}
    assert not [m for m in bpy.data.meshes if ".hull." in m.name]
    assert piece.rigid_body.collision_shape == "CONVEX_HULL"  # not an empty compound that falls through the ground
    dropped = ball(scene)
    path = play(scene, 1, 60, [dropped])
    assert path["Ball"][-1][2] == pytest.approx(ARM_TOP + BALL_RADIUS, abs=0.005)


def test_helpers_are_found_in_the_world_and_still_once_their_piece_left_it(scene):
    piece, helpers = channel_piece(scene, "AUTO")
    other, others = channel_piece(scene, "AUTO")  # another body's helpers in the same collection are not its
    assert sorted(h.name for h in collision_shapes.collision_helpers(piece)) == sorted(h.name for h in helpers)
    scene.rigidbody_world.collection.objects.unlink(piece)  # an artist took its rigid body away
    assert sorted(h.name for h in collision_shapes.collision_helpers(piece)) == sorted(h.name for h in helpers)
    collision_shapes.remove_collision_helpers(piece)
    assert {h.name for h in collision_shapes.collision_helpers(other)} == {h.name for h in others}
    assert [o for o in bpy.data.objects if collision_shapes.is_collision_helper(o)] == others


@pytest.mark.parametrize(
    "problem, message",
    [
        ("not_in_world", "not in the rigid body world"),
        ("passive", "passive body"),
        ("shape", "must be one of"),
        ("empty", "no vertices"),
    ],
)
def test_bad_requests_are_refused_and_make_nothing(scene, problem, message):
    data, center = centered(channel())
    piece = new_object(scene, "Channel", data, center)
    if problem != "not_in_world":
        add_body(scene, piece, "PASSIVE" if problem == "passive" else "ACTIVE")
    before = set(bpy.data.objects)
    shape = "SPHERE" if problem == "shape" else "AUTO"
    given = MeshData.empty() if problem == "empty" else data
    with pytest.raises(ValueError, match=message):
        setup_collision(scene, piece, given, shape)
    assert set(bpy.data.objects) == before


def test_compound_keyed_hidden_ghost_and_kinematic_before_its_frame_catches_the_ball_after(scene):
    # As the hand-over keys a piece: hidden before its cut frame, a kinematic ghost up to the release.
    piece, _helpers = channel_piece(scene, "AUTO")
    body = piece.rigid_body
    for path, frames, values in (
        ("hide_viewport", (9, 10), (1.0, 0.0)),
        ("hide_render", (9, 10), (1.0, 0.0)),
        ("rigid_body.kinematic", (1, 12, 13), (1.0, 1.0, 0.0)),
    ):
        for frame, value in zip(frames, values):
            owner, name = (body, "kinematic") if path.startswith("rigid_body") else (piece, path)
            setattr(owner, name, bool(value))
            owner.keyframe_insert(name, frame=frame)
    for frame, ghost in ((1, True), (11, False)):
        body.collision_collections = [i == GHOST_COLLECTION if ghost else i == 0 for i in range(20)]
        for i in (0, GHOST_COLLECTION):
            body.keyframe_insert("collision_collections", index=i, frame=frame)
    dropped = ball(scene, height=10.0)  # reaches the channel at about frame 32
    for _replay in range(2):
        path = play(scene, 1, 80, [dropped, piece])
        assert path["Ball"][-1][2] == pytest.approx(FLOOR_TOP + BALL_RADIUS, abs=0.005)
        assert np.abs(path["Channel"] - path["Channel"][0]).max() < 1e-3


def test_helpers_left_behind_by_a_deleted_piece_touch_nothing(scene):
    piece, helpers = channel_piece(scene, "AUTO")
    names = [h.name for h in helpers]
    bpy.data.objects.remove(piece)  # as the Delete operator does: the children stay, unparented
    orphans = [bpy.data.objects[name] for name in names]
    assert all(o.parent is None and o.rigid_body is not None for o in orphans)
    dropped = ball(scene)
    path = play(scene, 1, 60, [dropped, *orphans])
    assert path["Ball"][-1][2] == pytest.approx(BALL_RADIUS, abs=0.005)  # straight through onto the ground
    for name in names:
        assert np.abs(path[name] - path[name][0]).max() == 0.0


def test_deleting_a_piece_removes_its_helpers(scene, registered_addon):
    piece, helpers = channel_piece(scene, "AUTO")
    names = [h.name for h in helpers]
    with bpy.context.temp_override(selected_objects=[piece], active_object=piece, object=piece):
        bpy.ops.object.delete()
    bpy.context.view_layer.update()
    assert not [name for name in names if name in bpy.data.objects]
    assert not [m for m in bpy.data.meshes if ".hull." in m.name and m.users]


def test_an_open_piece_collides_as_one_hull(scene):
    sphere = primitives.uv_sphere(64, 32, radius=0.5)
    open_sphere = MeshData(sphere.positions, sphere.corner_verts[: sphere.face_offsets[-9]], sphere.face_offsets[:-8])
    data, _center = centered(open_sphere)
    piece = new_object(scene, "Bowl", data, (0.0, 0.0, 1.0))
    add_body(scene, piece)
    assert len(setup_collision(scene, piece, data, "AUTO")) == 1  # its signed volume says nothing of its shape
    heights = [lowest_point(piece, data) for _ in play_frames(scene, 1, 60)]
    # Its hull holds every vertex: it rests on it, lifted by at most the reduced hull's sagitta (2.4 % of 0.5 m).
    assert -0.001 < heights[-1] < 0.012


def test_suzanne_shattered_gets_few_helpers_out_of_sight(scene, registered_addon):
    import blade_slice

    bpy.ops.mesh.primitive_monkey_add(location=(0.0, 0.0, 1.5))
    pieces = blade_slice.shatter_object(bpy.context.object, 14, seed=1)
    helpers = [o for o in bpy.data.objects if collision_shapes.is_collision_helper(o)]
    per_piece = [len(collision_shapes.collision_helpers(p)) for p in pieces]
    assert max(per_piece) <= collision_shapes.MAX_HELPERS
    assert sum(per_piece) == len(helpers) < len(pieces)  # open pieces collide as one hull, most with no helper
    world = scene.rigidbody_world.collection
    assert all(list(h.users_collection) == [world] and not h.visible_get() for h in helpers)
    assert not [o for o in scene.collection.all_objects if collision_shapes.is_collision_helper(o)]
