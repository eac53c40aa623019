"""What pieces weigh and which pieces there are: masses that add up cut after cut, open meshes included, and
slivers that join their neighbour or are dropped with a note, never launched alone."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import blade_slice  # noqa: E402
from blade_slice.core.mesh.convex import solid_volume  # noqa: E402
from blade_slice.core.mesh.mass import is_closed  # noqa: E402
from blade_slice.cut.slicing import SliceOptions, cut_object  # noqa: E402
from blade_slice.mesh.mesh_io import read_mesh  # noqa: E402
from blade_slice.physics import rigid_bodies  # noqa: E402
from blade_slice.physics.hulls import hull_triangles, hull_volume  # noqa: E402
from blade_slice.ui.operators import cut_objects  # noqa: E402
from tests.support.quickhull import convex_hull as reference_hull  # noqa: E402
from tests.support.quickhull import hull_volume as reference_hull_volume  # noqa: E402

pytestmark = pytest.mark.usefixtures("registered_addon")

# Planes through Suzanne that leave pieces of all sizes, the ears and eyes falling into parts.
STROKES = [((0.0, 0.0, 0.1), (0.2, 0.1, 1.0)), ((0.35, 0.0, 0.0), (1.0, 0.2, 0.1)), ((0.0, -0.2, 0.0), (0.1, 1.0, 0.3))]


@pytest.fixture
def world(scene):
    rigid_bodies.ensure_rigid_body_world(scene)
    return scene


def suzanne(mass: float | None = 6.0) -> bpy.types.Object:
    bpy.ops.mesh.primitive_monkey_add()
    obj = bpy.context.object
    if mass is not None:
        bpy.context.scene.rigidbody_world.collection.objects.link(obj)
        obj.rigid_body.mass = mass
    return obj


def weight(piece: bpy.types.Object) -> float:
    """A piece's mass: its body's, which it has from the cut on."""
    return piece.rigid_body.mass


def world_volume(obj: bpy.types.Object) -> float:
    data, _ = read_mesh(obj)
    return solid_volume(data, hull_volume) * abs(np.linalg.det(np.array(obj.matrix_world)[:3, :3]))


def test_blenders_hull_volume_agrees_with_the_reference_hull():
    rng = np.random.default_rng(3)
    for points in (rng.normal(size=(64, 3)), rng.uniform(-1, 1, (262, 3)) * [2.0, 0.5, 0.01]):
        assert hull_volume(points) == pytest.approx(reference_hull_volume(points), rel=1e-5)
    assert hull_volume(np.zeros((3, 3))) == 0.0
    assert hull_volume(rng.normal(size=(20, 3)) * [1.0, 1.0, 0.0]) == pytest.approx(0.0, abs=1e-12)


def test_blenders_hull_triangles_close_the_reference_hull_and_leave_no_datablock():
    rng = np.random.default_rng(5)
    meshes = len(bpy.data.meshes)
    for points in (rng.normal(size=(300, 3)), rng.uniform(-1, 1, (100, 3)) * [3.0, 1.0, 0.2]):
        triangles = hull_triangles(points)
        corners = points[triangles]
        normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        heights = np.einsum("fk,nk->fn", normals, points) - np.einsum("fk,fk->f", normals, corners[:, 0])[:, None]
        outward = np.sign(np.einsum("fk,fk->f", normals, corners[:, 0] - points.mean(axis=0)))
        assert (heights * outward[:, None]).max() <= 1e-9  # every point on the inner side of every face
        edges = np.sort(triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        assert (np.unique(edges, axis=0, return_counts=True)[1] == 2).all()  # a closed surface
        assert set(np.unique(triangles)) == set(reference_hull(points).sources)  # the same corners
    assert len(bpy.data.meshes) == meshes
    assert hull_triangles(np.zeros((3, 3))).shape == (0, 3)


def test_suzanne_is_open_and_weighs_as_its_hull(world):
    obj = suzanne(mass=None)
    data, _ = read_mesh(obj)
    assert not is_closed(data)
    full_hull = reference_hull_volume(data.positions)
    assert 0.9 * full_hull < world_volume(obj) <= full_hull * (1 + 1e-6)  # inscribed in the hull, and close
    pieces = blade_slice.slice_object(obj, *STROKES[0])
    density = rigid_bodies.get_preferences().density  # the add-on's preference: the source has no body
    for piece in pieces:
        assert piece.rigid_body.mass == pytest.approx(max(density * world_volume(piece), 0.001), rel=1e-6)


def step_on(frames: int = 4) -> None:
    scene = bpy.context.scene
    for frame in range(scene.frame_current + 1, scene.frame_current + 1 + frames):
        scene.frame_set(frame)


@pytest.mark.parametrize("stepped", [False, True], ids=["at the cut", "after stepping"])
def test_recutting_suzanne_keeps_her_mass(world, stepped):
    obj = suzanne(mass=6.0)
    options = SliceOptions()
    pieces = list(cut_object(obj, *STROKES[0], options))
    if stepped:
        step_on()
    assert sum(weight(p) for p in pieces) == pytest.approx(6.0, rel=0.01)
    for stroke in STROKES[1:]:
        heaviest = max(pieces, key=weight)
        before = weight(heaviest)
        made = cut_object(heaviest, *stroke, options)
        assert made is not None and len(made) >= 2
        if stepped:
            step_on()
        assert sum(weight(p) for p in made) == pytest.approx(before, rel=0.01)
        pieces = [p for p in pieces if p is not heaviest] + list(made)
    assert sum(weight(p) for p in pieces) == pytest.approx(6.0, rel=0.01)
    # Shared out by volume: each piece's share of the mass is its share of the volume.
    volumes = np.array([world_volume(p) for p in made])
    masses = np.array([weight(p) for p in made])
    np.testing.assert_allclose(masses / masses.sum(), volumes / volumes.sum(), rtol=1e-6)


def two_boxes(link_object, gap: float, small: float) -> bpy.types.Object:
    """A 1 m box, and a `small` cube `gap` above its top corner, in one mesh."""
    mesh = bpy.data.meshes.new("Boxes")
    big = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    tiny = np.array([[x, y, z] for x in (0, small) for y in (0, small) for z in (0, small)]) + [0.5, 0.5, 0.5 + gap]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = [tuple(i + offset for i in quad) for offset in (0, 8) for quad in quads]
    mesh.from_pydata(np.concatenate([big, tiny]).tolist(), [], faces)
    mesh.update()
    return link_object(mesh, "Boxes")


@pytest.mark.parametrize("physics", [True, False])
def test_a_sliver_joins_the_nearest_piece_of_its_half(world, link_object, physics):
    obj = two_boxes(link_object, gap=0.01, small=0.01)
    pieces = blade_slice.slice_object(obj, (0, 0, 0), (0, 0, 1), physics=physics)
    assert (len(pieces.upper), len(pieces.lower)) == (1, 1) and pieces.dropped == 0
    assert len(pieces.upper[0].data.vertices) > len(pieces.lower[0].data.vertices)  # it carries the crumb
    if physics:
        assert sum(p.rigid_body.mass for p in pieces) == pytest.approx(
            rigid_bodies.get_preferences().density * (1.0 + 1e-6), rel=1e-6
        )


def test_without_a_sliver_size_the_crumb_is_a_piece_of_its_own(world, link_object):
    obj = two_boxes(link_object, gap=0.01, small=0.01)
    pieces = blade_slice.slice_object(obj, (0, 0, 0), (0, 0, 1), physics=False, sliver_size=0.0)
    assert (len(pieces.upper), len(pieces.lower)) == (2, 1)


def test_a_half_that_is_all_sliver_is_dropped_with_a_note(world, link_object):
    obj = two_boxes(link_object, gap=0.3, small=0.01)
    reports = []
    through_the_crumb = (0, 0, 0.5 + 0.3 + 0.005)
    made = cut_objects(
        bpy.context, [obj], through_the_crumb, (0, 0, 1), SliceOptions(), lambda _kinds, text: reports.append(text)
    )
    assert len(made) == 1  # the box with the crumb's lower half, which joined it
    assert len(made[0].data.vertices) == 16
    assert "Note: Boxes: 1 piece smaller than the Sliver Size dropped" in reports


def test_an_object_smaller_than_the_sliver_size_is_not_cut(world, link_object):
    bpy.ops.mesh.primitive_cube_add(size=0.01)
    obj = bpy.context.object
    names = {o.name for o in bpy.data.objects}
    with pytest.raises(blade_slice.SliceError, match="sliver size"):
        blade_slice.slice_object(obj, (0, 0, 0), (0, 0, 1))
    assert {o.name for o in bpy.data.objects} == names
    with pytest.raises(blade_slice.SliceError, match="sliver_size"):
        SliceOptions(sliver_size=-1.0)


def test_pieces_of_a_convex_piece_are_not_tested_for_convexity_again(world, monkeypatch):
    from blade_slice.physics import collision_shapes

    tested = []
    for test in ("concavity", "enclosing_hull_if_convex"):  # small pieces, and pieces with a helper
        real = getattr(collision_shapes, test)
        monkeypatch.setattr(
            collision_shapes, test, lambda mesh, *a, real=real, **k: tested.append(mesh) or real(mesh, *a, **k)
        )
    # Dense enough that even its quarters are over DIRECT_HULL_VERTICES and get a helper.
    bpy.ops.mesh.primitive_uv_sphere_add(segments=128, ring_count=64)
    ball = bpy.context.object
    world.rigidbody_world.collection.objects.link(ball)
    pieces = blade_slice.slice_object(ball, (0, 0, 0.1), (0.2, 0.1, 1.0))
    assert len(tested) == 2 and all(p[collision_shapes.CONVEX_KEY] for p in pieces)
    again = blade_slice.slice_object(pieces[0], pieces[0].matrix_world.translation, (1.0, 0.3, 0.2))
    assert len(tested) == 2  # its halves inherit what it was found to be
    for piece in again:
        assert piece[collision_shapes.CONVEX_KEY]
        assert len(collision_shapes.collision_helpers(piece)) == 1


def test_a_piece_cut_again_without_physics_takes_its_helpers_along(world):
    from blade_slice.physics import collision_shapes

    bpy.ops.mesh.primitive_uv_sphere_add(segments=128, ring_count=64)  # its halves get a helper
    ball = bpy.context.object
    world.rigidbody_world.collection.objects.link(ball)
    piece = blade_slice.slice_object(ball, (0, 0, 0.1), (0.2, 0.1, 1.0))[0]
    names = [h.name for h in collision_shapes.collision_helpers(piece)]
    assert names == [f"{piece.name}.hull.01"]
    blade_slice.slice_object(piece, piece.matrix_world.translation, (1.0, 0.0, 0.0), physics=False)
    assert not [name for name in names if name in bpy.data.objects]


@pytest.mark.parametrize("launched", [True, False])
@pytest.mark.parametrize("shape", ["open", "closed"])
def test_the_collision_shape_is_built_from_the_mesh_the_cut_wrote(world, monkeypatch, launched, shape):
    from blade_slice.mesh.mesh_io import read_fragment_geometry
    from blade_slice.physics import collision_shapes

    given = []
    real = collision_shapes.setup_collision

    def spied(scene, piece, mesh, *args, **kwargs):
        given.append((piece, mesh, kwargs.get("closed")))
        return real(scene, piece, mesh, *args, **kwargs)

    monkeypatch.setattr(collision_shapes, "setup_collision", spied)
    if shape == "open":
        obj = suzanne()
    else:
        bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24)
        obj = bpy.context.object
        world.rigidbody_world.collection.objects.link(obj)
    point, normal = STROKES[1]
    if launched:
        pieces = cut_objects(bpy.context, [obj], point, normal, SliceOptions(), lambda _kinds, _text: None)
    else:
        pieces = blade_slice.slice_object(obj, point, normal)
    assert len(pieces) >= 2 and sorted(p.name for p, _, _ in given) == sorted(p.name for p in pieces)
    for piece, mesh, closed in given:  # handed over, not read back: it must be what Blender holds
        stored = read_fragment_geometry(piece)
        assert mesh.positions.dtype == stored.positions.dtype
        for name in ("positions", "corner_verts", "face_offsets", "edges", "corner_edges"):
            assert np.array_equal(getattr(mesh, name), getattr(stored, name)), (piece.name, name)
        assert closed is is_closed(stored) is (shape == "closed")
