"""Input the slicer must survive: open and non-manifold meshes (open chains left
uncapped and counted, closed loops still capped), bad input (a ValueError naming the
problem), and the awkward but valid: empty meshes, planes that miss, degenerate faces."""

import numpy as np
import pytest

from blade_slice.core.mesh_data import Attribute, MeshData
from blade_slice.core.primitives import add_test_attributes, cube, join_meshes, open_grid, uv_sphere
from blade_slice.core.slicer import slice_mesh
from mesh_checks import (
    edges_match_faces, halves, face_area, is_closed_manifold, non_manifold_edge_count, signed_volume, slice_problems,
)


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


@pytest.mark.parametrize("point, normal", [((0, 0, 0.1), (0, 0, 1)), ((0, 0, 0.1), (0, 0.3, 1)),
                                           ((0, 2, 0), (0, 1, 0)), ((1, 1, 0), (1, -0.5, 0.2))])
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
            assert face_area(half)[caps].sum() == pytest.approx(4.0 * np.linalg.norm(normal) / abs(normal[2]),
                                                                rel=1e-12)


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
    mesh = MeshData.from_pydata(positions, tetrahedron_faces([0, 1, 2, 3], positions)
                                + tetrahedron_faces([0, 1, 4, 5], positions))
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


@pytest.mark.parametrize("point, normal, message", [
    ((0, 0, 0), (0, 0, 0), "zero length"),
    ((0, 0, 0), (1e-15, 0, 0), "zero length"),
    ((0, np.nan, 0), (0, 0, 1), "plane_point"),
    ((0, 0, 0), (0, np.inf, 1), "plane_normal"),
    ((0, 0), (0, 0, 1), "plane_point"),
    ((0, 0, 0), (0, 0, 1, 0), "plane_normal"),
])
def test_bad_planes_are_refused(point, normal, message):
    with pytest.raises(ValueError, match=message):
        slice_mesh(cube(), point, normal)


@pytest.mark.parametrize("options, message", [
    ({"cap_uv": "SPHERE"}, "cap_uv"),
    ({"cap_uv_size": 0.0}, "cap_uv_size"),
    ({"cap_uv_size": np.nan}, "cap_uv_size"),
    ({"uv_matrix": np.zeros((4, 4))}, "uv_matrix"),
])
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
    with pytest.raises(ValueError, match=r"edge uses a vertex index outside"):
        slice_mesh(mesh, (0, 0, 0), (0, 0, 1))
    mesh = cube()
    mesh.corner_edges[0] = mesh.num_edges
    with pytest.raises(ValueError, match=r"corner uses an edge index outside"):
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


def test_slicing_leaves_the_input_untouched():
    mesh = add_test_attributes(uv_sphere(16, 8))
    before = {"positions": mesh.positions.copy(), "corner_verts": mesh.corner_verts.copy(),
              "face_offsets": mesh.face_offsets.copy(), "edges": mesh.edges.copy(),
              "corner_edges": mesh.corner_edges.copy()}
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
        [[-1, 0, 0], [0, 0, 0], [1, 0, 0],          # a zero-area triangle across the plane
         [-1, 1, 0], [1, 1, 0], [1, 1, 0], [-1, 2, 0],  # a quad with two corners in one place
         [2, -1, 0], [2, 1, 0], [3, 0, 0]],          # an ordinary triangle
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
