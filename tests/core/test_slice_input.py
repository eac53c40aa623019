"""Input the slicer must survive: open and non-manifold meshes (open chains left
uncapped and counted, closed loops still capped), bad input (a ValueError naming the
problem), and the awkward but valid: empty meshes, planes that miss, degenerate faces.
The door (`MeshData` and its `validate`) refuses each kind of bad index, edge and option
that the strategies in strategies.py draw; every valid mesh in any integer type passes it."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mesh_checks import (
    edges_match_faces,
    face_area,
    halves,
    is_closed_manifold,
    non_manifold_edge_count,
    signed_volume,
    slice_problems,
)
from strategies import (
    INTEGER_DTYPES,
    assigned_indices,
    bad_material_indices,
    bad_positions,
    bad_tolerances,
    fractional_indices,
    meshes,
    mismatched_edges,
    out_of_range_indices,
)

from blade_slice.core.fracture.planes import check_cut_settings
from blade_slice.core.mesh.mesh_data import MAX_MATERIALS, Attribute, MeshData
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.meshes import add_test_attributes
from tests.support.primitives import cube, join_meshes, open_grid, uv_sphere


def without_faces(mesh, drop):
    drop = set(drop)
    return MeshData.from_pydata(mesh.positions, [f for i, f in enumerate(mesh.faces()) if i not in drop])


def bare(mesh):
    return MeshData(mesh.positions, mesh.corner_verts, mesh.face_offsets)


def equator_polygon_area(segments):
    return 0.5 * segments * np.sin(2 * np.pi / segments)


def faces_next_to_the_equator(mesh):
    """The quads just above and just below the first equator edge of a UV sphere."""
    z = mesh.positions[:, 2]
    faces = mesh.faces()
    touching = [i for i, f in enumerate(faces) if len(f) == 4 and np.count_nonzero(np.abs(z[f]) < 1e-12) == 2]
    first_edge = sorted(set(faces[touching[0]]) & set(np.flatnonzero(np.abs(z) < 1e-12).tolist()))
    return [i for i in touching if set(first_edge) <= set(faces[i])]


# -- open and non-manifold input -------------------------------------------------------


def test_open_grid_is_split_and_left_open():
    mesh = open_grid(4, 4)
    point, normal = (0.1, 0.0, 0.0), (1.0, 0.2, 0.0)
    result = slice_mesh(mesh, point, normal)
    assert slice_problems(mesh, result, point, normal, closed=False) == []
    assert result.open_chains > 0 and result.cap_loops == 0
    assert len(result.upper_cap_faces) == len(result.lower_cap_faces) == 0
    assert face_area(result.upper).sum() + face_area(result.lower).sum() == pytest.approx(4.0, rel=1e-12)


def test_hole_away_from_the_cut_does_not_stop_the_cap():
    mesh = without_faces(uv_sphere(16, 8), range(16))  # no north pole fan
    result = slice_mesh(mesh, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert slice_problems(mesh, result, (0, 0, 0), (0, 0, 1), closed=False) == []
    assert result.cap_loops == 1 and result.open_chains == 0
    for half, caps in halves(result):
        assert face_area(half)[caps].sum() == pytest.approx(equator_polygon_area(16), rel=1e-12)


def test_hole_on_one_side_of_the_cut_leaves_only_that_side_uncapped():
    sphere = uv_sphere(16, 8)
    above = [i for i in faces_next_to_the_equator(sphere) if sphere.positions[sphere.faces()[i]][:, 2].max() > 0.1]
    mesh = without_faces(sphere, above)
    result = slice_mesh(mesh, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert slice_problems(mesh, result, (0, 0, 0), (0, 0, 1), closed=False) == []
    assert result.open_chains == 1 and result.cap_loops == 1
    assert len(result.upper_cap_faces) == 0
    assert face_area(result.lower)[result.lower_cap_faces].sum() == pytest.approx(equator_polygon_area(16), rel=1e-12)


def test_closed_loops_are_capped_next_to_open_chains():
    sphere = uv_sphere(16, 8)
    open_sphere = without_faces(sphere, faces_next_to_the_equator(sphere))  # open across the cut on both sides
    moved = MeshData(open_sphere.positions + [3.0, 0.0, 0.0], open_sphere.corner_verts, open_sphere.face_offsets)
    mesh = join_meshes(bare(cube()), moved)
    result = slice_mesh(mesh, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert slice_problems(mesh, result, (0, 0, 0), (0, 0, 1), closed=False) == []
    assert result.open_chains == 1 and result.cap_loops == 1
    for half, caps in halves(result):
        assert face_area(half)[caps].sum() == pytest.approx(4.0, rel=1e-12)  # the cube's square only


@pytest.mark.parametrize(
    "point, normal",
    [((0, 0, 0.1), (0, 0, 1)), ((0, 0, 0.1), (0, 0.3, 1)), ((0, 2, 0), (0, 1, 0)), ((1, 1, 0), (1, -0.5, 0.2))],
)
def test_a_fin_on_a_non_manifold_edge_is_cut_without_harm(point, normal):
    base = cube()
    top, bottom = (int(np.flatnonzero((base.positions == p).all(axis=1))[0]) for p in ([1, 1, 1], [1, 1, -1]))
    mesh = MeshData.from_pydata(base.positions.tolist() + [[1, 3, -1], [1, 3, 1]], base.faces() + [[bottom, 8, 9, top]])
    assert non_manifold_edge_count(mesh) == 1
    result = slice_mesh(mesh, point, normal)
    assert slice_problems(mesh, result, point, normal, closed=False) == []
    if abs(normal[2]) > 0.5:  # crossing the cube and the fin: the cube's square is capped, the fin is not
        assert result.open_chains >= 1 and result.cap_loops == 1
        for half, caps in halves(result):
            assert face_area(half)[caps].sum() == pytest.approx(
                4.0 * np.linalg.norm(normal) / abs(normal[2]), rel=1e-12
            )


def cubes_sharing_a_corner():
    """Two cubes, [-1, 1]^3 and [1, 3]^3, welded at the corner (1, 1, 1): a non-manifold vertex."""
    a = bare(cube())
    mesh = join_meshes(a, MeshData(a.positions + 2.0, a.corner_verts, a.face_offsets))
    shared_a = int(np.flatnonzero((a.positions == [1, 1, 1]).all(axis=1))[0])
    shared_b = 8 + int(np.flatnonzero((a.positions == [-1, -1, -1]).all(axis=1))[0])
    faces = [[shared_a if v == shared_b else (v if v < shared_b else v - 1) for v in f] for f in mesh.faces()]
    return MeshData.from_pydata(np.delete(mesh.positions, shared_b, axis=0), faces)


def test_plane_through_a_shared_corner_separates_the_two_cubes():
    mesh = cubes_sharing_a_corner()
    result = slice_mesh(mesh, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0))
    assert slice_problems(mesh, result, (1, 1, 1), (1, 1, 1)) == []
    assert result.cap_loops == 0 and result.crossings == 0
    assert signed_volume(result.upper) == pytest.approx(8.0) and signed_volume(result.lower) == pytest.approx(8.0)
    assert result.upper.positions.min(axis=0).tolist() == [1.0, 1.0, 1.0]


def test_sections_touching_at_a_shared_corner_get_a_cap_each():
    mesh = cubes_sharing_a_corner()
    result = slice_mesh(mesh, (1.0, 1.0, 1.0), (1.0, -1.0, 0.0))
    assert slice_problems(mesh, result, (1, 1, 1), (1, -1, 0)) == []
    assert result.cap_loops == 2
    for half, caps in halves(result):
        np.testing.assert_allclose(face_area(half)[caps], [4 * np.sqrt(2)] * 2, rtol=1e-12)


def tetrahedron_faces(vertices, positions):
    """The four faces of a tetrahedron, each wound to face away from the opposite vertex."""
    faces = []
    for k in range(4):
        face = [v for i, v in enumerate(vertices) if i != k]
        p = positions[face]
        if np.cross(p[1] - p[0], p[2] - p[0]) @ (positions[vertices[k]] - p[0]) > 0:
            face = face[::-1]
        faces.append(face)
    return faces


def test_two_solids_sharing_an_edge_across_the_plane_get_a_cap_each():
    # two tetrahedra on the edge 0-1 make a section of two triangles touching at a point
    positions = np.array([[0, 0, -1], [0, 0, 1], [1, 1, 0], [1, -1, 0.1], [-1, 1, 0.1], [-1, -1, 0]], float)
    mesh = MeshData.from_pydata(
        positions, tetrahedron_faces([0, 1, 2, 3], positions) + tetrahedron_faces([0, 1, 4, 5], positions)
    )
    assert non_manifold_edge_count(mesh) == 1
    result = slice_mesh(mesh, (0.0, 0.0, 0.3), (0.0, 0.0, 1.0))
    assert slice_problems(mesh, result, (0, 0, 0.3), (0, 0, 1), closed=False) == []
    assert result.cap_loops == 2
    for half, caps in halves(result):
        assert half.face_sizes[caps].tolist() == [3, 3]
    volume = sum(signed_volume(h) for h in (result.upper, result.lower))
    assert volume == pytest.approx(signed_volume(mesh), rel=1e-12)


# -- bad input ---------------------------------------------------------------------------


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_positions_are_refused(value):
    mesh = cube()
    mesh.positions[3, 1] = value
    with pytest.raises(ValueError, match=r"vertex 3 has a NaN or infinite position"):
        slice_mesh(mesh, (0, 0, 0), (0, 0, 1))


@pytest.mark.parametrize(
    "point, normal, message",
    [
        ((0, 0, 0), (0, 0, 0), "zero length"),
        ((0, 0, 0), (1e-15, 0, 0), "zero length"),
        ((0, np.nan, 0), (0, 0, 1), "plane_point"),
        ((0, 0, 0), (0, np.inf, 1), "plane_normal"),
        ((0, 0), (0, 0, 1), "plane_point"),
        ((0, 0, 0), (0, 0, 1, 0), "plane_normal"),
    ],
)
def test_bad_planes_are_refused(point, normal, message):
    with pytest.raises(ValueError, match=message):
        slice_mesh(cube(), point, normal)


NOT_NUMBERS = [1j, (0, 0, 1j), {"x": 0}, "0 0 1", None, [0, [0, 1], 0], b"abc", object()]


@pytest.mark.parametrize("value", NOT_NUMBERS)
@pytest.mark.parametrize("argument", ["plane_point", "plane_normal"])
def test_a_plane_that_is_not_numbers_is_refused_by_name(argument, value):
    plane = {"plane_point": (0, 0, 0.5), "plane_normal": (0, 0, 1), argument: value}
    with pytest.raises(ValueError, match=rf"^{argument} must be 3 finite numbers, got "):
        slice_mesh(cube(), plane["plane_point"], plane["plane_normal"])


@pytest.mark.parametrize("value", NOT_NUMBERS + [True, "1.0", (1.0,), np.ones(2)])
def test_a_cap_uv_size_that_is_not_a_number_is_refused_by_name(value):
    with pytest.raises(ValueError, match=r"^cap_uv_size must be a positive number, got "):
        slice_mesh(cube(), (0, 0, 0.5), (0, 0, 1), cap_uv_size=value)


@pytest.mark.parametrize("value", [v for v in NOT_NUMBERS if v is not None] + [np.eye(4) * 1j, np.eye(3)])  # None: none
def test_a_uv_matrix_that_is_not_a_matrix_of_numbers_is_refused_by_name(value):
    with pytest.raises(ValueError, match=r"^uv_matrix must be an invertible 4x4 matrix"):
        slice_mesh(cube(), (0, 0, 0.5), (0, 0, 1), uv_matrix=value)


def along_plane(normal, distance: float, count: int) -> np.ndarray:
    """`count` offsets of length `distance` in directions spread round the plane of `normal`."""
    e1 = np.cross(normal, [0.6, 0.8, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal / np.linalg.norm(normal), e1)
    angles = 2 * np.pi * np.arange(count) / count
    return distance * (np.outer(np.cos(angles), e1) + np.outer(np.sin(angles), e2))


@pytest.mark.parametrize(
    "normal, distance",
    # A tilted plane's far point fixes it only to that point's rounding, distance * 1e-16.
    [
        ((0.0, 0.0, 1.0), 1e8),
        ((0.0, 0.0, 1.0), 1e12),
        ((0.0, 0.0, 1.0), 1e15),
        ((0.3, -0.2, 0.9), 1e8),
        ((0.3, -0.2, 0.9), 1e9),
    ],
)
def test_a_plane_given_by_a_point_far_along_it_cuts_as_the_point_near_the_mesh_does(normal, distance):
    mesh = uv_sphere(16, 8)
    near = np.array([0.0, 0.0, 0.1])
    expected = slice_mesh(mesh, near, normal)
    for offset in along_plane(np.asarray(normal), distance, 16):
        result = slice_mesh(mesh, near + offset, normal)
        assert slice_problems(mesh, result, near, normal) == []
        for half, reference in ((result.upper, expected.upper), (result.lower, expected.lower)):
            assert half.faces() == reference.faces()
            np.testing.assert_allclose(half.positions, reference.positions, rtol=0, atol=distance * 1e-15)


@pytest.mark.parametrize("scale", [1e154, 1e300])
def test_a_normal_of_huge_components_cuts_as_its_direction(scale):
    mesh = uv_sphere(16, 8)
    expected = slice_mesh(mesh, (0.0, 0.0, 0.1), (1.0, 1.0, 1.0))
    result = slice_mesh(mesh, (0.0, 0.0, 0.1), (scale, scale, scale))
    assert not result.missed
    for half, reference in ((result.upper, expected.upper), (result.lower, expected.lower)):
        assert half.faces() == reference.faces()
        np.testing.assert_array_equal(half.positions, reference.positions)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"cap_uv": "SPHERE"}, "cap_uv"),
        ({"cap_uv": np.array(["BOUNDS"])}, "cap_uv"),
        ({"cap_uv_size": 0.0}, "cap_uv_size"),
        ({"cap_uv_size": np.nan}, "cap_uv_size"),
        ({"uv_matrix": np.zeros((4, 4))}, "uv_matrix"),
    ],
)
def test_bad_options_are_refused(options, message):
    with pytest.raises(ValueError, match=message):
        slice_mesh(cube(), (0, 0, 0), (0, 0, 1), **options)


def test_corner_vertex_out_of_range_is_refused():
    mesh = cube()
    mesh.corner_verts[5] = 8
    with pytest.raises(ValueError, match=r"corner 5 uses vertex 8, outside 0..7"):
        slice_mesh(mesh, (0, 0, 0), (0, 0, 1))
    mesh.corner_verts[5] = -1
    with pytest.raises(ValueError, match=r"corner 5 uses vertex -1"):
        slice_mesh(mesh, (0, 0, 0), (0, 0, 1))


def test_edge_indices_out_of_range_are_refused():
    mesh = cube()
    mesh.edges[2, 1] = 99
    with pytest.raises(ValueError, match=r"edge 2 uses vertex 99, outside 0\.\.7"):
        slice_mesh(mesh, (0, 0, 0), (0, 0, 1))
    mesh = cube()
    mesh.corner_edges[0] = mesh.num_edges
    with pytest.raises(ValueError, match=r"corner 0 uses edge 12, outside 0\.\.11"):
        slice_mesh(mesh, (0, 0, 0), (0, 0, 1))


def test_face_offsets_that_do_not_fit_the_corners_are_refused():
    mesh = cube()
    mesh.face_offsets[-1] -= 1
    with pytest.raises(ValueError, match="face_offsets"):
        slice_mesh(mesh, (0, 0, 0), (0, 0, 1))


@pytest.mark.parametrize("domain", ["POINT", "EDGE", "FACE", "CORNER"])
def test_attribute_of_the_wrong_length_is_refused_by_name(domain):
    mesh = add_test_attributes(cube())
    size = mesh.domain_size(domain)
    mesh.attributes["too_short"] = Attribute(domain, np.zeros(size - 1, np.float32), "FLOAT")
    with pytest.raises(ValueError, match=rf"'too_short' on {domain} has {size - 1} values"):
        slice_mesh(mesh, (0, 0, 0), (0, 0, 1))


# -- the door: MeshData and validate -----------------------------------------------------


def arrays_of(mesh):
    names = ("positions", "corner_verts", "face_offsets", "edges", "corner_edges")
    return {name: getattr(mesh, name) for name in names}


@given(out_of_range_indices())
def test_indices_out_of_range_are_refused_in_every_integer_type(bad):
    with pytest.raises(ValueError, match=bad.message):
        bad.build()


@given(fractional_indices())
def test_indices_that_are_not_whole_numbers_are_refused(bad):
    with pytest.raises(ValueError, match=bad.message):
        bad.build()


@given(assigned_indices())
def test_validate_refuses_index_arrays_changed_after_construction(bad):
    with pytest.raises(ValueError, match=bad.message):
        bad.build()


@given(mismatched_edges())
def test_edges_that_do_not_match_the_faces_are_refused(bad):
    with pytest.raises(ValueError, match=bad.message):
        bad.build()


@given(bad_positions())
def test_non_finite_positions_are_refused_by_validate(mesh):
    with pytest.raises(ValueError, match=r"vertex \d+ has a NaN or infinite position"):
        mesh.validate()


@given(meshes(), st.sampled_from(INTEGER_DTYPES + (np.float32, np.float64, "list")))
def test_every_valid_mesh_is_taken_in_any_type_that_holds_its_indices(mesh, dtype):
    arrays = arrays_of(mesh)
    largest = max(
        [int(arrays[n].max(initial=0)) for n in ("corner_verts", "edges", "corner_edges")] + [mesh.num_corners]
    )
    if dtype != "list" and np.dtype(dtype).kind in "iu" and largest > np.iinfo(dtype).max:
        dtype = np.int64
    converted = {
        name: (a.tolist() if dtype == "list" else a.astype(dtype)) if name != "positions" else a
        for name, a in arrays.items()
    }
    taken = MeshData(**converted)
    taken.validate()
    for name, array in arrays.items():
        assert getattr(taken, name).dtype == (array.dtype if name == "positions" else np.int32)
        np.testing.assert_array_equal(getattr(taken, name), array)
    again = MeshData(arrays["positions"], converted["corner_verts"], converted["face_offsets"])
    np.testing.assert_array_equal(again.edges, mesh.edges[: len(again.edges)])


@pytest.mark.parametrize("dtype", INTEGER_DTYPES)
def test_from_pydata_refuses_a_vertex_index_beyond_32_bits_instead_of_wrapping_it(dtype):
    faces = np.array([[0, 1, 2], [0, 2, 3]], dtype=dtype)
    if np.iinfo(dtype).max >= 2**32 + 1:
        faces[1, 2] = 2**32 + 1  # as int32 this would be vertex 1
        with pytest.raises(ValueError, match=r"corner 5 uses vertex 4294967297, outside 0\.\.3"):
            MeshData.from_pydata(np.eye(4, 3), faces)
    faces[1, 2] = np.iinfo(dtype).max
    with pytest.raises(ValueError, match=rf"corner 5 uses vertex {np.iinfo(dtype).max}, outside 0\.\.3"):
        MeshData.from_pydata(np.eye(4, 3), faces)


def test_from_pydata_refuses_fractional_indices_instead_of_truncating_them():
    with pytest.raises(ValueError, match=r"corner_verts must hold whole numbers, but value 1 is 1\.9"):
        MeshData.from_pydata(np.eye(4, 3), [[0, 1.9, 2]])
    with pytest.raises(ValueError, match=r"edges must hold whole numbers, but value 1 is 2\.5"):
        MeshData.from_pydata(np.eye(4, 3), [[0, 1, 2]], edges=[[0, 2.5]])
    assert MeshData.from_pydata(np.eye(4, 3), [[0, 1.0, 2]]).faces() == [[0, 1, 2]]


def test_int64_indices_beyond_32_bits_assigned_after_construction_are_refused():
    mesh = cube()
    mesh.corner_verts = mesh.corner_verts.astype(np.int64)
    mesh.corner_verts[3] = 2**32  # seen as 32 bits, vertex 0
    with pytest.raises(ValueError, match="corner_verts must be an int32 array .* got an array of int64"):
        mesh.validate()
    with pytest.raises(ValueError, match="corner_verts must be an int32 array"):
        slice_mesh(mesh, (0, 0, 0), (0, 0, 1))


def test_int16_corner_verts_assigned_after_construction_are_refused_not_a_crash():
    mesh = cube()
    mesh.corner_verts = mesh.corner_verts.astype(np.int16)
    with pytest.raises(ValueError, match="corner_verts must be an int32 array .* got an array of int16"):
        mesh.validate()
    assert MeshData(mesh.positions, mesh.corner_verts, mesh.face_offsets).faces() == cube().faces()


def test_edges_and_corner_edges_that_do_not_match_the_faces_are_refused():
    mesh = cube()
    corner_edges = mesh.corner_edges.copy()
    corner_edges[[0, 1]] = corner_edges[[1, 0]]  # each corner names its neighbour's edge
    with pytest.raises(ValueError, match=r"edges do not match the faces: corner 0 of face 0 goes from vertex"):
        MeshData(mesh.positions, mesh.corner_verts, mesh.face_offsets, mesh.edges, corner_edges)
    edges = mesh.edges.copy()
    edges[mesh.corner_edges[7]] = [5, 5]
    with pytest.raises(ValueError, match="edges do not match the faces"):
        MeshData(mesh.positions, mesh.corner_verts, mesh.face_offsets, edges, mesh.corner_edges)
    with pytest.raises(ValueError, match="corner_edges has 23 values for 24 corners"):
        MeshData(mesh.positions, mesh.corner_verts, mesh.face_offsets, mesh.edges, mesh.corner_edges[:-1])
    with pytest.raises(ValueError, match="corner_edges must be given together with edges"):
        MeshData(mesh.positions, mesh.corner_verts, mesh.face_offsets, corner_edges=mesh.corner_edges)


def test_loose_edges_that_a_face_has_are_not_added_twice_and_others_are_checked():
    mesh = MeshData.from_pydata(np.eye(5, 3), [[0, 1, 2]], edges=[[1, 0], [3, 4], [4, 3], [2, 1]])
    assert sorted(map(sorted, mesh.edges.tolist())) == [[0, 1], [0, 2], [1, 2], [3, 4]]
    assert edges_match_faces(mesh)
    with pytest.raises(ValueError, match=r"loose edge 0 uses vertex 5, outside 0\.\.4"):
        mesh.add_loose_edges([[0, 5]])
    with pytest.raises(ValueError, match=r"edges must have 2 numbers per row, got an array of shape \(1, 3\)"):
        MeshData.from_pydata(np.eye(5, 3), [[0, 1, 2]], edges=[[0, 1, 2]])


@pytest.mark.parametrize(
    "positions, message",
    [
        (np.zeros((4, 2)), r"positions must have 3 numbers per row, got an array of shape \(4, 2\)"),
        (np.array([["a", "b", "c"]] * 3), "positions must be numbers, got an array of <U1"),
    ],
)
def test_positions_of_the_wrong_shape_or_type_are_refused(positions, message):
    with pytest.raises(ValueError, match=message):
        MeshData(positions, [0, 1, 2], [0, 3])


@given(bad_tolerances())
def test_bad_tolerances_are_refused(tolerance):
    with pytest.raises(ValueError, match="tolerance must be a fraction of the mesh's size, from 0 up to 1"):
        slice_mesh(cube(), (0, 0, 0.1), (0, 0, 1), tolerance=tolerance)


@pytest.mark.parametrize("tolerance", [np.nan, -1.0, np.inf])
def test_tolerance_nan_negative_or_infinite_is_refused(tolerance):
    with pytest.raises(ValueError, match=rf"tolerance must be .* got {tolerance}"):
        slice_mesh(cube(), (0, 0, 0.1), (0, 0, 1), tolerance=tolerance)


@given(bad_material_indices())
def test_bad_cap_material_indices_are_refused(index):
    with pytest.raises(ValueError, match=rf"cap_material_index must be a whole number from 0 to {MAX_MATERIALS - 1}"):
        slice_mesh(cube(), (0, 0, 0.1), (0, 0, 1), cap_material_index=index)


def test_cap_material_index_beyond_32_bits_is_refused_not_wrapped():
    with pytest.raises(ValueError, match="cap_material_index must be a whole number from 0 to 32766, got 1099511"):
        slice_mesh(cube(), (0, 0, 0.1), (0, 0, 1), cap_material_index=2**40)
    result = slice_mesh(cube(), (0, 0, 0.1), (0, 0, 1), cap_material_index=np.int64(MAX_MATERIALS - 1))
    assert result.upper.attributes["material_index"].data[result.upper_cap_faces].tolist() == [MAX_MATERIALS - 1]


@pytest.mark.parametrize("values", [[-1, 0, 0, 0, 0, 0], [0, 0, MAX_MATERIALS, 0, 0, 0]])
def test_material_indices_out_of_range_are_refused(values):
    mesh = cube()
    with pytest.raises(ValueError, match=rf"face {int(np.argmax(np.array(values) != 0))} has material_index"):
        mesh.add_attribute("material_index", "FACE", np.array(values, np.int32), "INT")
    mesh.attributes["material_index"] = Attribute("FACE", np.array(values, np.int64), "INT")
    with pytest.raises(ValueError, match=rf"outside 0\.\.{MAX_MATERIALS - 1}"):
        slice_mesh(mesh, (0, 0, 0.1), (0, 0, 1))


@pytest.mark.parametrize("min_size", [np.nan, np.inf])
def test_shatter_refuses_a_minimum_size_that_is_not_a_number(min_size):
    with pytest.raises(ValueError, match="--min-size must be a finite number"):
        check_cut_settings(0.3, min_size, names=("--jitter", "--min-size"))


def test_slicing_leaves_the_input_untouched():
    mesh = add_test_attributes(uv_sphere(16, 8))
    before = {
        "positions": mesh.positions.copy(),
        "corner_verts": mesh.corner_verts.copy(),
        "face_offsets": mesh.face_offsets.copy(),
        "edges": mesh.edges.copy(),
        "corner_edges": mesh.corner_edges.copy(),
    }
    attributes = {name: a.data.copy() for name, a in mesh.attributes.items()}
    slice_mesh(mesh, (0.0, 0.0, 0.1), (0.2, 0.0, 1.0), cap_material_index=3)
    for name, array in before.items():
        np.testing.assert_array_equal(getattr(mesh, name), array)
    assert set(mesh.attributes) == set(attributes)
    for name, data in attributes.items():
        np.testing.assert_array_equal(mesh.attributes[name].data, data)


# -- awkward but valid -------------------------------------------------------------------


def test_empty_mesh_gives_two_empty_halves():
    for mesh in (MeshData.empty(), MeshData.empty(like=add_test_attributes(cube()))):
        result = slice_mesh(mesh, (0, 0, 0), (0, 0, 1))
        assert result.upper.is_empty() and result.lower.is_empty()
        assert result.crossings == 0 and result.missed
        assert set(result.upper.attributes) == set(result.lower.attributes) == set(mesh.attributes)


@pytest.mark.parametrize("height, upper_is_input", [(5.0, False), (-5.0, True), (1.0, False), (-1.0, True)])
def test_plane_that_misses_or_only_touches_leaves_the_mesh_whole(height, upper_is_input):
    mesh = add_test_attributes(cube())
    result = slice_mesh(mesh, (0.0, 0.0, height), (0.0, 0.0, 1.0))
    assert result.missed and result.crossings == 0
    whole, empty = (result.upper, result.lower) if upper_is_input else (result.lower, result.upper)
    assert empty.is_empty() and empty.num_faces == 0
    assert set(empty.attributes) == set(mesh.attributes)
    np.testing.assert_array_equal(whole.positions, mesh.positions)
    assert whole.faces() == mesh.faces()
    assert len(result.upper_cap_faces) == len(result.lower_cap_faces) == 0


def test_degenerate_faces_are_cut_without_error():
    mesh = MeshData.from_pydata(
        [
            [-1, 0, 0],
            [0, 0, 0],
            [1, 0, 0],  # a zero-area triangle across the plane
            [-1, 1, 0],
            [1, 1, 0],
            [1, 1, 0],
            [-1, 2, 0],  # a quad with two corners in one place
            [2, -1, 0],
            [2, 1, 0],
            [3, 0, 0],
        ],  # an ordinary triangle
        [[0, 1, 2], [3, 4, 5, 6], [7, 8, 9]],
    )
    add_test_attributes(mesh)
    point, normal = (0.5, 0.0, 0.0), (1.0, 0.1, 0.0)
    result = slice_mesh(mesh, point, normal)
    for half, _ in halves(result):
        half.validate()
    total = face_area(result.upper).sum() + face_area(result.lower).sum()
    assert total == pytest.approx(face_area(mesh).sum(), rel=1e-12)
    assert result.crossings > 0


@pytest.mark.parametrize("x", [0.0, 0.5, 0.25])
def test_closed_mesh_with_a_zero_area_face_still_gives_closed_halves(x):
    # The cube's top gets a midpoint m on its y = 1 edge a-b, and the zero-area triangle
    # (m, a, b) closes the seam between the top (a-m-b) and the side (b-a).
    base = cube()
    a, b = (int(np.flatnonzero((base.positions == p).all(axis=1))[0]) for p in ([-1, 1, 1], [1, 1, 1]))
    faces = base.faces()
    top = [i for i, f in enumerate(faces) if np.all(base.positions[f][:, 2] == 1)][0]
    k = faces[top].index(b)
    assert faces[top][k - 1] == a or faces[top][(k + 1) % 4] == a
    at = k if faces[top][k - 1] == a else k + 1
    faces[top] = faces[top][:at] + [8] + faces[top][at:]
    first, second = (a, b) if faces[top][at - 1] == a else (b, a)
    mesh = MeshData.from_pydata(base.positions.tolist() + [[0.0, 1.0, 1.0]], faces + [[8, first, second]])
    assert is_closed_manifold(mesh) and np.min(face_area(mesh)) == 0
    point, normal = (x, 0.0, 0.0), (1.0, 0.0, 0.0)
    result = slice_mesh(mesh, point, normal)
    for half, _ in halves(result):
        half.validate()
        assert edges_match_faces(half) and is_closed_manifold(half)
    assert signed_volume(result.upper) + signed_volume(result.lower) == pytest.approx(8.0, rel=1e-12)


@pytest.mark.parametrize("wraps", [1, 40, 3000])
def test_edges_whose_32_bit_keys_wrap_onto_each_other_are_distinct_and_a_repeat_among_them_is_refused(wraps):
    """Edge keys `lower * vertex count + higher` are sorted wrapped to 32 bits: with 130,562 vertices, the
    edges (i, 40000 + i) and (32896 + i, 39744 + i) wrap to one key (32896 * 130562 = 2**32 + 256), yet they
    differ: the edges of repeated wrapped keys are told apart by their exact keys, however many there are."""
    count = 130_562
    i = np.arange(wraps)
    edges = np.concatenate([np.stack([i, 40000 + i], axis=1), np.stack([32896 + i, 39744 + i], axis=1), [[5, 7]]])
    keys = (edges[:, 0] * count + edges[:, 1]) % 2**32
    assert len(np.unique(keys)) == wraps + 1
    no_faces = (np.zeros((count, 3)), np.zeros(0, np.int32), [0])
    assert MeshData(*no_faces, edges, np.zeros(0, np.int32)).num_edges == 2 * wraps + 1
    repeated = np.concatenate([edges, [[39744, 32896]]])
    with pytest.raises(ValueError, match=f"edges {wraps} and {2 * wraps + 1} both join vertices 32896 and 39744"):
        MeshData(*no_faces, repeated, np.zeros(0, np.int32))


@pytest.mark.parametrize("seed", range(3))
def test_a_repeated_edge_among_wrapped_keys_of_a_randomly_numbered_mesh_is_found_and_named(seed):
    """A 131k-vertex grid numbered at random has edge keys that wrap onto each other in 32 bits; it is taken
    as it is, and the same edges with one of them repeated (the wraps left in place) are refused, naming
    the two edges as a plain search names them."""
    rng = np.random.default_rng(seed)
    grid = open_grid(362, 362)
    renumber = rng.permutation(grid.num_vertices).astype(np.int32)
    shuffled = MeshData(
        grid.positions[np.argsort(renumber)],
        renumber[grid.corner_verts],
        grid.face_offsets,
        renumber[grid.edges],
        grid.corner_edges,
    )
    low, high = np.sort(shuffled.edges, axis=1).T.astype(np.int64)
    assert len(np.unique((low * shuffled.num_vertices + high) % 2**32)) < shuffled.num_edges  # wraps
    repeated = int(rng.integers(shuffled.num_edges))
    edges = np.concatenate([shuffled.edges, shuffled.edges[[repeated]][:, ::-1]])
    a, b = shuffled.edges[repeated]
    with pytest.raises(ValueError, match=f"edges {repeated} and {shuffled.num_edges} both join vertices {a} and {b};"):
        MeshData(shuffled.positions, shuffled.corner_verts, shuffled.face_offsets, edges, shuffled.corner_edges)


def test_two_edges_joining_the_same_vertices_or_a_vertex_to_itself_are_refused():
    mesh = cube()
    doubled = np.concatenate([mesh.edges, mesh.edges[[3]][:, ::-1]])
    with pytest.raises(ValueError, match=r"edges 3 and 12 both join vertices 1 and 2; each pair of vertices has at"):
        MeshData(mesh.positions, mesh.corner_verts, mesh.face_offsets, doubled, mesh.corner_edges)
    looped = np.concatenate([mesh.edges, [[6, 6]]])
    with pytest.raises(ValueError, match="edge 12 joins vertex 6 to itself"):
        MeshData(mesh.positions, mesh.corner_verts, mesh.face_offsets, looped, mesh.corner_edges)
    with pytest.raises(ValueError, match="edges 0 and 12 both join vertices 0 and 1"):
        mesh.add_loose_edges([[1, 0]])
    assert len(mesh.edges) == 12  # a refused edge is not added


@pytest.mark.parametrize(
    "face, vertex",
    [
        ([0, 1, 1, 2], 1),
        ([0, 1, 2, 1], 1),
        ([0, 1, 0], 0),
        ([3, 4, 5, 6, 7, 8, 4, 2], 4),
        ([2, 3, 4, 5, 6, 7, 8, 2], 2),
        ([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 5], 5),  # a large face (a cap) sorts its corners
    ],
)
def test_a_face_that_uses_a_vertex_twice_is_refused(face, vertex):
    positions = np.random.default_rng(1).normal(size=(12, 3))
    with pytest.raises(ValueError, match=rf"face 1 uses vertex {vertex} twice; a face's corners are distinct"):
        MeshData.from_pydata(positions, [[0, 1, 2], face])
    assert MeshData.from_pydata(positions, [[0, 1, 2], list(range(12))]).num_faces == 2
