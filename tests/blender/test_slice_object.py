"""`blade_slice.slice_object`: one Blender object cut by a world plane into two new objects.

Each case of the issue's list (cube, UV sphere with two UV maps and a colour
attribute, Suzanne, a torus, an object with non-uniform scale under a rotated
parent, a mesh with custom normals) is cut by a tilted plane, and the halves
are judged in world space against what the source was before the cut.
Physics stays off here (`physics=False`); the operator tests check that
fragments become rigid bodies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import bmesh  # noqa: E402  (only there with bpy)

import blade_slice  # noqa: E402
from blade_slice.core import MeshData  # noqa: E402
from blade_slice.core.mesh.mass import mass_properties  # noqa: E402
from blade_slice.core.mesh.transforms import transform_points  # noqa: E402
from blade_slice.cut import fragments  # noqa: E402
from blade_slice.cut.cap_material import CAP_MATERIAL_NAME, CAP_TAG  # noqa: E402
from blade_slice.cut.fragments import CUTS_KEY, ROOT_KEY, SOURCE_KEY  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402

# World-space distances: positions are float32 in object space, a few units across.
PLANE_TOLERANCE = 1e-5
POSITION_TOLERANCE = 2e-5
VALUE_TOLERANCE = 1e-5
TILTED_NORMAL = np.array([0.31, -0.22, 0.92]) / np.linalg.norm([0.31, -0.22, 0.92])
# Off the centre so the plane passes through no vertex of the primitives.
PLANE_OFFSET = np.array([0.013, -0.021, 0.037])


pytestmark = pytest.mark.usefixtures("registered_addon")


# -- looking at objects ----------------------------------------------------------


@dataclass
class Snapshot:
    """An object's mesh as read by the add-on, with its world matrix, taken at one moment."""

    data: MeshData
    matrix: np.ndarray
    materials: list

    @property
    def world(self) -> np.ndarray:
        return transform_points(self.matrix, self.data.positions)

    @property
    def world_volume(self) -> float:
        return mass_properties(self.data).volume * abs(float(np.linalg.det(self.matrix[:3, :3])))

    def material_indices(self) -> np.ndarray:
        attribute = self.data.attributes.get("material_index")
        return attribute.data if attribute is not None else np.zeros(self.data.num_faces, np.int32)

    def face_corners(self, face: int) -> range:
        return range(int(self.data.face_offsets[face]), int(self.data.face_offsets[face + 1]))


def snapshot(obj) -> Snapshot:
    data, _ = mesh_io.read_mesh(obj)
    return Snapshot(data, np.array(obj.matrix_world, dtype=np.float64), [slot.material for slot in obj.material_slots])


def world_positions(obj) -> np.ndarray:
    """The object's base-mesh vertices in world space."""
    local = np.empty((len(obj.data.vertices), 3), np.float32)
    obj.data.vertices.foreach_get("co", local.reshape(-1))
    return transform_points(np.array(obj.matrix_world, dtype=np.float64), local)


def signed_distance(points: np.ndarray, plane_co, plane_no) -> np.ndarray:
    normal = np.asarray(plane_no, dtype=np.float64)
    return (points - np.asarray(plane_co, dtype=np.float64)) @ (normal / np.linalg.norm(normal))


def cap_material() -> bpy.types.Material:
    tagged = [material for material in bpy.data.materials if material.get(CAP_TAG)]
    assert len(tagged) == 1, f"expected one shared cap material, found {tagged}"
    return tagged[0]


def cap_faces(piece: Snapshot, material) -> np.ndarray:
    """Faces of `piece` whose material is `material` (the cap's slot)."""
    slots = [index for index, slot_material in enumerate(piece.materials) if slot_material == material]
    assert len(slots) == 1, f"{material.name} should be in exactly one slot, it is in {slots}"
    return np.flatnonzero(piece.material_indices() == slots[0])


def faces_on_plane(piece: Snapshot, plane_co, plane_no) -> np.ndarray:
    return faces_on_planes(piece, [(plane_co, plane_no)])


def faces_on_planes(piece: Snapshot, planes) -> np.ndarray:
    """Faces of `piece` lying wholly on one of the (point, normal) planes."""
    on_any = np.zeros(piece.data.num_faces, bool)
    for plane_co, plane_no in planes:
        on_plane = np.abs(signed_distance(piece.world, plane_co, plane_no)) < PLANE_TOLERANCE
        on_any |= np.logical_and.reduceat(on_plane[piece.data.corner_verts], piece.data.face_offsets[:-1])
    return np.flatnonzero(on_any)


def nearest_distances(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    return np.sqrt(((points[:, None, :] - targets[None, :, :]) ** 2).sum(axis=2)).min(axis=1)


def datablocks() -> dict[str, set[str]]:
    return {kind: set(getattr(bpy.data, kind).keys()) for kind in ("objects", "meshes", "materials", "node_groups")}


# -- where a cut corner came from ---------------------------------------------------


def source_edge_of_corners(source: Snapshot, piece: Snapshot, face: int) -> tuple[int, list[tuple[int, int, float]]]:
    """The source face that piece face `face` was cut from, and for each of its corners the
    source face's edge it lies on as (corner, next corner, t along the edge).

    The piece's corners are source vertices or points where the plane crossed
    an edge of that face, so all of them lie on its boundary; no other face
    holds them all (a piece of a face shares at most one edge with a neighbour).
    A non-planar face the cut fanned (docs/caps.md) is crossed on its fan's
    diagonals, from its first corner, too."""
    points = piece.world[piece.data.corner_verts[list(piece.face_corners(face))]]
    source_world = source.world
    best = None
    for candidate in _candidate_faces(source, points):
        corners = list(source.face_corners(candidate))
        segments = [(corners[k], corners[(k + 1) % len(corners)]) for k in range(len(corners))]
        segments += [(corners[0], corners[k]) for k in range(2, len(corners) - 1)]
        starts, ends = (source_world[source.data.corner_verts[[s[i] for s in segments]]] for i in (0, 1))
        along = ends - starts
        t = np.clip(np.einsum("pkx,kx->pk", points[:, None, :] - starts[None], along) / (along**2).sum(axis=1), 0, 1)
        gaps = np.linalg.norm(points[:, None, :] - (starts[None] + t[..., None] * along[None]), axis=2)
        nearest = gaps.argmin(axis=1)
        worst = gaps[np.arange(len(points)), nearest].max()
        if best is None or worst < best[0]:
            edges = [(*segments[k], float(t[p, k])) for p, k in enumerate(nearest)]
            best = (worst, candidate, edges)
    assert best is not None and best[0] < POSITION_TOLERANCE, f"piece face {face} lies on no source face"
    return best[1], best[2]


def _candidate_faces(source: Snapshot, points: np.ndarray) -> np.ndarray:
    world = source.world[source.data.corner_verts]
    starts = source.data.face_offsets[:-1]
    lo, hi = np.minimum.reduceat(world, starts), np.maximum.reduceat(world, starts)
    margin = POSITION_TOLERANCE
    inside = (lo[:, None, :] <= points[None] + margin) & (points[None] - margin <= hi[:, None, :])
    return np.flatnonzero(inside.all(axis=(1, 2)))


def assert_side_faces_come_from_source(source: Snapshot, piece: Snapshot, caps: np.ndarray, attribute_names) -> None:
    """Every non-cap face keeps its source face's material, and its attributes at the cut
    are the source face's values interpolated along the edge the corner lies on."""
    is_cap = np.zeros(piece.data.num_faces, bool)
    is_cap[caps] = True
    source_materials = source.material_indices()
    piece_materials = piece.material_indices()
    for face in np.flatnonzero(~is_cap):
        source_face, edges = source_edge_of_corners(source, piece, int(face))
        source_material = source.materials[source_materials[source_face]] if source.materials else None
        assert piece.materials[piece_materials[face]] == source_material, f"material of face {face}"
        for name in attribute_names:
            want_attribute, got_attribute = source.data.attributes[name], piece.data.attributes[name]
            for corner, (a, b, t) in zip(piece.face_corners(int(face)), edges):
                if want_attribute.domain == "POINT":
                    start, end = (want_attribute.data[source.data.corner_verts[c]] for c in (a, b))
                    got = got_attribute.data[piece.data.corner_verts[corner]]
                else:
                    start, end = want_attribute.data[a], want_attribute.data[b]
                    got = got_attribute.data[corner]
                np.testing.assert_allclose(
                    got,
                    start + t * (end - start),
                    atol=VALUE_TOLERANCE,
                    err_msg=f"{name} at corner {corner} of face {face}",
                )


# -- the test list ----------------------------------------------------------------


def make_cube(add_primitive):
    obj = add_primitive("cube", size=2.0, location=(0.5, -0.3, 0.2), rotation=(0.3, 0.1, -0.4))
    for name in ("Red", "Blue"):
        obj.data.materials.append(bpy.data.materials.new(name))
    indices = np.arange(len(obj.data.polygons), dtype=np.int32) % 2
    obj.data.polygons.foreach_set("material_index", indices)
    obj.data.update()
    return obj


def make_sphere_with_two_uv_maps_and_colours(add_primitive):
    rng = np.random.default_rng(7)
    obj = add_primitive("uv_sphere", segments=16, ring_count=8, radius=1.2)
    mesh = obj.data
    mesh.uv_layers.new(name="Second").uv.foreach_set("vector", rng.random(len(mesh.loops) * 2, dtype=np.float32))
    colours = mesh.color_attributes.new("Paint", "FLOAT_COLOR", "POINT")
    colours.data.foreach_set("color", rng.random(len(mesh.vertices) * 4, dtype=np.float32))
    mesh.update()
    return obj


def make_suzanne(add_primitive):
    return add_primitive("monkey", rotation=(0.4, 0.0, 0.7))


def make_torus(add_primitive):
    return add_primitive("torus", major_segments=24, minor_segments=10, rotation=(math.pi / 2, 0.2, 0.0))


def make_scaled_under_rotated_parent(add_primitive):
    parent = bpy.data.objects.new("Parent", None)
    bpy.context.scene.collection.objects.link(parent)
    parent.location = (1.0, -2.0, 0.5)
    parent.rotation_euler = (0.5, -0.3, 1.1)
    parent.scale = (1.3, 0.8, 1.1)
    obj = add_primitive("cylinder", vertices=12, radius=1.0, depth=2.0)
    obj.parent = parent
    obj.location = (0.4, 0.2, -0.3)
    obj.rotation_euler = (0.2, 0.9, -0.4)
    obj.scale = (1.0, 2.5, 0.4)
    bpy.context.view_layer.update()
    return obj


def make_custom_normals(add_primitive):
    obj = add_primitive("uv_sphere", segments=12, ring_count=6)
    mesh = obj.data
    rng = np.random.default_rng(3)
    normals = rng.normal(size=(len(mesh.vertices), 3)) + 3 * np.array([v.co for v in mesh.vertices])
    mesh.normals_split_custom_set_from_vertices((normals / np.linalg.norm(normals, axis=1)[:, None]).tolist())
    mesh.update()
    assert mesh.has_custom_normals
    return obj


CASES = {
    "cube": (make_cube, True),
    "uv_sphere_two_uv_maps_colours": (make_sphere_with_two_uv_maps_and_colours, True),
    "suzanne": (make_suzanne, False),
    "torus": (make_torus, True),
    "non_uniform_scale_rotated_parent": (make_scaled_under_rotated_parent, True),
    "custom_normals": (make_custom_normals, True),
}
CLOSED_CASES = [name for name, (_, closed) in CASES.items() if closed]


@dataclass
class Cut:
    source: Snapshot
    source_name: str
    plane_co: np.ndarray
    plane_no: np.ndarray
    upper_object: bpy.types.Object
    lower_object: bpy.types.Object

    @property
    def pieces(self) -> list[Snapshot]:
        return [snapshot(self.upper_object), snapshot(self.lower_object)]


def cut_through_middle(obj) -> Cut:
    source = snapshot(obj)
    world = source.world
    plane_co = 0.5 * (world.min(axis=0) + world.max(axis=0)) + PLANE_OFFSET
    name = obj.name
    pieces = blade_slice.slice_object(
        obj, plane_co, TILTED_NORMAL, physics=False, separate_parts=False
    )  # the halves, each whole; parts: test_slice_parts.py
    assert pieces is not None, "the plane through the middle missed"
    return Cut(source, name, plane_co, TILTED_NORMAL, *pieces)


@pytest.fixture(params=list(CASES))
def case_cut(request, add_primitive) -> Cut:
    make, _closed = CASES[request.param]
    return cut_through_middle(make(add_primitive))


@pytest.fixture(params=CLOSED_CASES)
def closed_cut(request, add_primitive) -> Cut:
    return cut_through_middle(CASES[request.param][0](add_primitive))


def test_halves_validate_clean(case_cut):
    for obj in (case_cut.upper_object, case_cut.lower_object):
        assert obj.type == "MESH" and len(obj.data.polygons) > 0
        assert obj.data.validate(verbose=True) is False, f"Blender had to fix {obj.name}"


def test_halves_lie_on_their_side_and_the_cut_on_the_plane(case_cut):
    upper, lower = case_cut.pieces
    plane = (case_cut.plane_co, case_cut.plane_no)
    assert signed_distance(upper.world, *plane).min() > -PLANE_TOLERANCE
    assert signed_distance(lower.world, *plane).max() < PLANE_TOLERANCE
    source_world = case_cut.source.world
    for piece in (upper, lower):
        # A vertex is a source vertex, or new and on the plane (where an edge crossed it).
        new = nearest_distances(piece.world, source_world) > POSITION_TOLERANCE
        assert new.any(), "the cut made no vertex on the plane"
        assert np.abs(signed_distance(piece.world[new], *plane)).max() < PLANE_TOLERANCE
    # Together the halves hold every source vertex where it was.
    both = np.concatenate([upper.world, lower.world])
    assert nearest_distances(source_world, both).max() < POSITION_TOLERANCE


def test_cap_faces_are_the_faces_on_the_plane_and_use_the_cap_slot(case_cut):
    material = cap_material()
    assert material.name == CAP_MATERIAL_NAME
    for piece in case_cut.pieces:
        assert piece.materials[: len(case_cut.source.materials)] == case_cut.source.materials
        assert len(piece.materials) == max(len(case_cut.source.materials), 1) + 1
        caps = cap_faces(piece, material)
        assert np.array_equal(caps, faces_on_plane(piece, case_cut.plane_co, case_cut.plane_no))


def test_closed_halves_are_capped_and_their_volumes_add_up(closed_cut):
    upper, lower = closed_cut.pieces
    material = cap_material()
    for piece in (upper, lower):
        assert len(cap_faces(piece, material)) > 0
        assert piece.world_volume > 0
    source_volume = closed_cut.source.world_volume
    assert upper.world_volume + lower.world_volume == pytest.approx(source_volume, rel=1e-4)


def test_origin_is_the_centre_of_mass_and_the_world_transform_is_kept(closed_cut):
    source_linear = closed_cut.source.matrix[:3, :3]
    for piece in closed_cut.pieces:
        size = float(np.ptp(piece.data.positions, axis=0).max())
        assert np.abs(mass_properties(piece.data).center_of_mass).max() < 1e-5 * size
        np.testing.assert_allclose(piece.matrix[:3, :3], source_linear, atol=1e-6)


def test_side_faces_keep_materials_and_interpolate_attributes_at_the_cut(case_cut):
    source = case_cut.source
    names = [
        name
        for name, attribute in source.data.attributes.items()
        if attribute.domain in ("POINT", "CORNER") and not attribute.is_discrete and not attribute.is_normal
    ]
    assert "UVMap" in names
    material = cap_material()
    for piece in case_cut.pieces:
        assert set(names) <= set(piece.data.attributes)
        assert_side_faces_come_from_source(source, piece, cap_faces(piece, material), names)


def test_sphere_keeps_both_uv_maps_and_the_colour_attribute(add_primitive):
    obj = make_sphere_with_two_uv_maps_and_colours(add_primitive)
    cut = cut_through_middle(obj)
    for fragment in (cut.upper_object, cut.lower_object):
        mesh = fragment.data
        assert [layer.name for layer in mesh.uv_layers] == ["UVMap", "Second"]
        assert mesh.uv_layers.active.name == "UVMap"
        assert mesh.color_attributes.active_color_name == "Paint"
        assert mesh.color_attributes["Paint"].domain == "POINT"


def test_custom_normals_are_kept(add_primitive):
    cut = cut_through_middle(make_custom_normals(add_primitive))
    for fragment in (cut.upper_object, cut.lower_object):
        assert fragment.data.has_custom_normals


def test_planar_uvs_stay_affine_across_the_cut(add_primitive):
    """A cube whose UVs are an affine function of position on every face: any correct
    interpolation along an edge gives the same function at the new corners."""
    obj = add_primitive("cube", rotation=(0.2, 0.5, 0.1))
    mesh = obj.data
    projection = np.array([[0.3, -0.2, 0.1], [0.05, 0.25, -0.4]])
    offset = np.array([0.5, 0.4])
    local = np.array([v.co for v in mesh.vertices])
    corner_verts = np.array([loop.vertex_index for loop in mesh.loops])
    uvs = local[corner_verts] @ projection.T + offset
    mesh.uv_layers.active.uv.foreach_set("vector", uvs.astype(np.float32).reshape(-1))
    inverse = np.linalg.inv(np.array(obj.matrix_world))
    cut = cut_through_middle(obj)
    material = cap_material()
    for piece in cut.pieces:
        caps = cap_faces(piece, material)
        side = np.ones(piece.data.num_corners, bool)
        side[np.concatenate([list(piece.face_corners(int(face))) for face in caps])] = False
        source_local = transform_points(inverse, piece.world)
        expected = source_local[piece.data.corner_verts] @ projection.T + offset
        np.testing.assert_allclose(piece.data.attributes["UVMap"].data[side], expected[side], atol=VALUE_TOLERANCE)


# -- what a cut makes and what it leaves ----------------------------------------------------


def test_returns_two_new_objects_in_the_source_collections(add_primitive, scene):
    obj = add_primitive("cube")
    props = bpy.data.collections.new("Props")
    scene.collection.children.link(props)
    props.objects.link(obj)
    before = set(bpy.data.objects)
    pieces = blade_slice.slice_object(obj, (0.0, 0.0, 0.25), (0.0, 0.0, 1.0), physics=False)
    assert isinstance(pieces, tuple) and len(pieces) == 2
    upper, lower = pieces
    assert upper not in before and lower not in before and upper != lower
    for fragment in pieces:
        assert {c.name for c in fragment.users_collection} == {scene.collection.name, "Props"}
    # `upper` is on the side the normal points to.
    assert world_positions(upper)[:, 2].min() == pytest.approx(0.25, abs=PLANE_TOLERANCE)
    assert world_positions(lower)[:, 2].max() == pytest.approx(0.25, abs=PLANE_TOLERANCE)


def test_the_collections_of_an_object_are_found_as_blender_lists_them(add_primitive, scene):
    """`fragments.users_collection` asks each collection for the object by name: it gives
    `Object.users_collection`, in order, for an object in a nested collection, its scene's and a second scene's,
    and for one in its scene's alone."""
    obj = add_primitive("cube")
    outer, inner = bpy.data.collections.new("Outer"), bpy.data.collections.new("Inner")
    scene.collection.children.link(outer)
    outer.children.link(inner)
    inner.objects.link(obj)
    other = bpy.data.scenes.new("Other")
    other.collection.objects.link(obj)
    bystander = add_primitive("cube")
    try:
        for probe in (obj, bystander):
            assert fragments.users_collection(probe) == probe.users_collection
        assert len(fragments.users_collection(obj)) == 3  # Inner, the two scenes' own
    finally:
        bpy.data.scenes.remove(other)


def test_an_object_moved_just_before_is_cut_where_it_now_is(add_primitive):
    obj = add_primitive("cube")
    obj.location = (10.0, 0.0, 0.0)  # no view layer update: the cut must see the move itself
    pieces = blade_slice.slice_object(obj, (10.3, 0.0, 0.0), (1.0, 0.0, 0.0), physics=False)
    assert pieces is not None
    upper, lower = pieces
    assert world_positions(upper)[:, 0].min() == pytest.approx(10.3, abs=PLANE_TOLERANCE)
    assert world_positions(lower)[:, 0].max() == pytest.approx(10.3, abs=PLANE_TOLERANCE)


def test_source_is_removed_with_its_mesh_by_default(add_primitive):
    obj = add_primitive("cube")
    name, mesh_name = obj.name, obj.data.name
    blade_slice.slice_object(obj, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), physics=False)
    assert name not in bpy.data.objects
    assert mesh_name not in bpy.data.meshes
    assert None not in list(bpy.context.view_layer.objects)


def test_keep_source_hides_it_unchanged(add_primitive):
    obj = add_primitive("cube")
    positions = world_positions(obj)
    blade_slice.slice_object(obj, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), physics=False, keep_source=True)
    assert obj.name in bpy.data.objects
    assert obj.hide_get() and obj.hide_render
    assert np.array_equal(world_positions(obj), positions)


def test_linked_duplicate_keeps_its_mesh_unchanged(add_primitive, link_object):
    obj = add_primitive("cube")
    duplicate = link_object(obj.data, "Duplicate")
    duplicate.location = (5.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    mesh, positions = duplicate.data, world_positions(duplicate)
    blade_slice.slice_object(obj, (0.0, 0.0, 0.1), (0.0, 0.3, 1.0), physics=False)
    assert duplicate.data == mesh and mesh.name in bpy.data.meshes
    assert len(mesh.vertices) == 8 and len(mesh.polygons) == 6
    assert np.array_equal(world_positions(duplicate), positions)


def test_lineage_is_recorded_and_carried_through_recuts(add_primitive):
    obj = add_primitive("cube")
    obj.name = "Crate"
    upper, _lower = blade_slice.slice_object(obj, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), physics=False)
    assert (upper[ROOT_KEY], upper[SOURCE_KEY], upper[CUTS_KEY]) == ("Crate", "Crate", 1)
    first_name = upper.name
    again = blade_slice.slice_object(upper, (0.0, 0.0, 0.5), (1.0, 0.0, 0.2), physics=False)
    for fragment in again:
        assert (fragment[ROOT_KEY], fragment[SOURCE_KEY], fragment[CUTS_KEY]) == ("Crate", first_name, 2)
        assert fragment.name.startswith("Crate")


def test_cap_material_is_made_once_and_shared(add_primitive):
    first = add_primitive("cube", location=(-3.0, 0.0, 0.0))
    second = add_primitive("uv_sphere", location=(3.0, 0.0, 0.0))
    pieces = [
        *blade_slice.slice_object(first, (0.0, 0.0, 0.2), (0.0, 0.0, 1.0), physics=False),
        *blade_slice.slice_object(second, (0.0, 0.0, 0.2), (0.0, 0.0, 1.0), physics=False),
    ]
    material = cap_material()
    for fragment in pieces:
        assert [slot.material for slot in fragment.material_slots].count(material) == 1


def test_a_chosen_cap_material_is_used(add_primitive):
    obj = add_primitive("cube")
    steel = bpy.data.materials.new("Steel")
    for fragment in blade_slice.slice_object(obj, (0.0, 0.0, 0.3), (0.0, 0.0, 1.0), physics=False, cap_material=steel):
        piece = snapshot(fragment)
        assert np.array_equal(cap_faces(piece, steel), faces_on_plane(piece, (0, 0, 0.3), (0, 0, 1)))
    assert not [material for material in bpy.data.materials if material.get(CAP_TAG)]


def test_a_cap_material_can_be_named(add_primitive):
    obj = add_primitive("cube")
    steel = bpy.data.materials.new("Steel")
    for fragment in blade_slice.slice_object(
        obj, (0.0, 0.0, 0.3), (0.0, 0.0, 1.0), physics=False, cap_material="Steel"
    ):
        assert [slot.material for slot in fragment.material_slots] == [None, steel]


def test_an_unknown_cap_material_is_a_clear_error(add_primitive):
    obj = add_primitive("cube")
    before = datablocks()
    with pytest.raises(blade_slice.SliceError, match="Nonexistent"):
        blade_slice.slice_object(obj, (0.0, 0.0, 0.3), (0.0, 0.0, 1.0), physics=False, cap_material="Nonexistent")
    assert datablocks() == before


def test_a_missing_plane_returns_none_and_changes_nothing(add_primitive):
    obj = add_primitive("cube")
    positions = world_positions(obj)
    before = datablocks()
    assert blade_slice.slice_object(obj, (0.0, 0.0, 1.5), (0.0, 0.0, 1.0), physics=False) is None
    assert datablocks() == before
    assert not obj.hide_get()
    assert np.array_equal(world_positions(obj), positions)


@pytest.mark.parametrize("kind", ["EMPTY", "CAMERA", "LIGHT"])
def test_objects_without_a_mesh_are_refused(kind, link_object):
    data = {
        "EMPTY": lambda: None,
        "CAMERA": lambda: bpy.data.cameras.new("Camera"),
        "LIGHT": lambda: bpy.data.lights.new("Light", "POINT"),
    }[kind]()
    obj = link_object(data, "Thing")
    before = datablocks()
    with pytest.raises(blade_slice.SliceError, match="Thing"):
        blade_slice.slice_object(obj, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), physics=False)
    assert datablocks() == before


@pytest.mark.parametrize(
    "plane_co, plane_no",
    [
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ((0.0, 0.0, 0.0), (1e-20, 0.0, 0.0)),
        ((0.0, math.nan, 0.0), (0.0, 0.0, 1.0)),
        ((0.0, 0.0, 0.0), (0.0, math.nan, 1.0)),
        ((math.inf, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ],
    ids=["zero normal", "tiny normal", "nan point", "nan normal", "infinite point"],
)
def test_a_bad_plane_is_a_clear_error_and_makes_nothing(plane_co, plane_no, add_primitive):
    obj = add_primitive("cube")
    before = datablocks()
    with pytest.raises(blade_slice.SliceError, match="plane"):
        blade_slice.slice_object(obj, plane_co, plane_no, physics=False)
    assert datablocks() == before


def test_every_fragment_keeps_the_slots_linked_to_the_object(add_primitive):
    # The second fragment takes what the first found (`fragments.FragmentMaker`).
    obj = add_primitive("cube")
    obj.data.materials.append(bpy.data.materials.new("Paint"))
    decal = bpy.data.materials.new("Decal")
    obj.material_slots[0].link = "OBJECT"
    obj.material_slots[0].material = decal
    pieces = blade_slice.slice_object(obj, (0.0, 0.0, 0.2), (0.0, 0.0, 1.0), physics=False)
    assert len(pieces) == 2
    for piece in pieces:
        assert (piece.material_slots[0].link, piece.material_slots[0].material) == ("OBJECT", decal)


def test_a_mesh_with_a_position_not_finite_is_refused_by_name_and_makes_nothing(add_primitive):
    # The mesh is checked once, where it is read: the cut does not check it again.
    obj = add_primitive("cube")
    obj.data.vertices[3].co.x = math.nan
    before = datablocks()
    with pytest.raises(blade_slice.SliceError, match=rf"{obj.name}: vertex 3 has a NaN or infinite position"):
        blade_slice.slice_object(obj, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), physics=False)
    assert datablocks() == before


def test_a_failure_half_way_leaves_nothing_made(add_primitive, monkeypatch):
    obj = add_primitive("cube")
    # Reading vertex groups updates the depsgraph, so the view layer has seen the first half.
    obj.vertex_groups.new(name="Group").add(range(8), 0.5, "REPLACE")
    positions = world_positions(obj)
    before = datablocks()
    write_mesh = mesh_io.write_mesh
    calls = []

    def fail_on_second_half(*args, **kwargs):
        calls.append(args)
        if len(calls) == 2:
            raise RuntimeError("disk full")
        return write_mesh(*args, **kwargs)

    monkeypatch.setattr(mesh_io, "write_mesh", fail_on_second_half)
    with pytest.raises(RuntimeError, match="disk full"):
        blade_slice.slice_object(obj, (0.0, 0.0, 0.2), (0.0, 0.0, 1.0), physics=False)
    assert len(calls) == 2
    assert datablocks() == before
    assert None not in list(bpy.context.view_layer.objects)
    assert obj.name in bpy.data.objects and not obj.hide_get()
    assert np.array_equal(world_positions(obj), positions)


def test_fragments_keep_the_parent(add_primitive):
    obj = make_scaled_under_rotated_parent(add_primitive)
    parent = obj.parent
    pieces = blade_slice.slice_object(obj, obj.matrix_world.translation, (0.0, 0.0, 1.0), physics=False)
    before = [world_positions(fragment) for fragment in pieces]
    parent.location.x += 2.0
    bpy.context.view_layer.update()
    for fragment, positions in zip(pieces, before):
        assert fragment.parent == parent
        np.testing.assert_allclose(world_positions(fragment), positions + [2.0, 0.0, 0.0], atol=POSITION_TOLERANCE)


@pytest.mark.parametrize("use_evaluated", [True, False])
def test_modifiers_are_applied_unless_told_otherwise(use_evaluated, add_primitive):
    obj = add_primitive("cube")
    array = obj.modifiers.new("Array", "ARRAY")
    array.count = 3  # the cube three times along x, to x = 5
    pieces = blade_slice.slice_object(obj, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), physics=False, use_evaluated=use_evaluated)
    reach = max(world_positions(fragment)[:, 0].max() for fragment in pieces)
    assert reach == pytest.approx(5.0 if use_evaluated else 1.0, abs=PLANE_TOLERANCE)


def test_the_cut_sees_edit_mode_changes(add_primitive):
    obj = add_primitive("cube")
    bpy.ops.object.mode_set(mode="EDIT")
    bm = bmesh.from_edit_mesh(obj.data)
    for vert in bm.verts:
        if vert.co.z > 0:
            vert.co.z = 3.0
    bmesh.update_edit_mesh(obj.data)
    # At z = 2 the plane would miss the cube as it was before the edit.
    upper, lower = blade_slice.slice_object(obj, (0.0, 0.0, 2.0), (0.0, 0.0, 1.0), physics=False)
    assert world_positions(upper)[:, 2].max() == pytest.approx(3.0, abs=PLANE_TOLERANCE)
    assert world_positions(lower)[:, 2].min() == pytest.approx(-1.0, abs=PLANE_TOLERANCE)
    assert bpy.context.mode == "OBJECT"
    for fragment in (upper, lower):
        assert fragment.data.validate(verbose=True) is False


# -- listeners ---------------------------------------------------------------------------


@pytest.fixture
def listeners():
    added = []

    def add(listener):
        blade_slice.add_slice_listener(listener)
        added.append(listener)

    yield add
    for listener in added:
        blade_slice.remove_slice_listener(listener)


def test_listeners_hear_every_cut(add_primitive, listeners):
    heard = []
    listeners(lambda *args: heard.append(args))
    obj = add_primitive("cube")
    pieces = blade_slice.slice_object(obj, (0.0, 0.0, 0.2), (0.0, 0.0, 2.0), physics=False)
    assert len(heard) == 1
    source_name, uppers, lowers, plane_co, plane_no = heard[0]
    assert (source_name, uppers, lowers) == ("Cube", pieces.upper, pieces.lower)
    upper, lower = pieces
    assert np.allclose(plane_co, (0.0, 0.0, 0.2)) and np.allclose(plane_no, (0.0, 0.0, 1.0))
    blade_slice.slice_object(upper, (0.0, 0.0, 0.5), (1.0, 0.0, 0.0), physics=False)
    assert len(heard) == 2
    assert blade_slice.slice_object(bpy.data.objects[lower.name], (0, 0, 9), (0, 0, 1), physics=False) is None
    assert len(heard) == 2, "a miss is not a cut"


def test_a_failing_listener_does_not_break_the_cut(add_primitive, listeners):
    heard = []

    def broken(*args):
        raise RuntimeError("listener bug")

    listeners(broken)
    listeners(lambda *args: heard.append(args))
    obj = add_primitive("cube")
    pieces = blade_slice.slice_object(obj, (0.0, 0.0, 0.2), (0.0, 0.0, 1.0), physics=False)
    assert pieces is not None and all(fragment.name in bpy.data.objects for fragment in pieces)
    assert "Cube" not in bpy.data.objects
    assert len(heard) == 1


def test_a_listener_must_be_callable():
    with pytest.raises(TypeError):
        blade_slice.add_slice_listener("not a function")


# -- cutting fragments again -------------------------------------------------------------


def test_ten_recuts_of_one_fragment_stay_valid(add_primitive):
    rng = np.random.default_rng(11)
    obj = make_sphere_with_two_uv_maps_and_colours(add_primitive)
    obj.data.materials.append(bpy.data.materials.new("Skin"))
    volume = snapshot(obj).world_volume
    fragment, kept, planes = obj, [], []
    for cut in range(1, 11):
        centre = mass_properties(snapshot(fragment).data).center_of_mass
        plane_co = transform_points(np.array(fragment.matrix_world), centre[None])[0]
        normal = rng.normal(size=3)
        planes.append((plane_co, normal))
        pieces = blade_slice.slice_object(fragment, plane_co, normal, physics=False)
        assert pieces is not None, f"cut {cut} through the centre of mass missed"
        material = cap_material()
        for piece_object in pieces:
            assert piece_object.data.validate(verbose=True) is False, f"cut {cut}"
            assert piece_object[CUTS_KEY] == cut
            piece = snapshot(piece_object)
            assert [slot.material for slot in piece_object.material_slots].count(material) == 1
            # Caps of earlier cuts keep the cap material; nothing else gets it.
            caps = cap_faces(piece, material)
            assert np.isin(faces_on_plane(piece, plane_co, normal), caps).all()
            assert np.array_equal(caps, faces_on_planes(piece, planes))
        fragment = pieces[cut % 2]
        kept.append(pieces[1 - cut % 2])
    total = sum(snapshot(piece).world_volume for piece in [*kept, fragment])
    assert total == pytest.approx(volume, rel=1e-4)
