"""How attributes follow a cut: POINT values interpolated along the cut edge, CORNER
values per face corner (so UV seams survive), FACE values copied to the pieces, EDGE
values to both parts of a split edge, normals renormalized, integers and booleans
taken from the nearer end."""

import numpy as np
import pytest
from mesh_checks import (
    checked_slice,
    face_area,
    face_normals_area_weighted,
    halves,
    tag_source_faces,
    vertex_sources,
)

from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.ragged import corner_faces
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.meshes import add_test_attributes, affine_test_field
from tests.support.primitives import c_prism, cube, prism, torus, uv_sphere

MESHES = {
    "sphere": lambda: uv_sphere(16, 8),
    "torus": lambda: torus(16, 6),
    "c_prism": c_prism,
    "star": lambda: prism(
        np.array([[1, 0], [0.3, 0.3], [0, 1], [-0.3, 0.3], [-1, 0], [-0.3, -0.3], [0, -1], [0.3, -0.3]], float), 0.5
    ),
}
PLANE = ((0.05, -0.02, 0.04), (0.35, 0.25, 1.0))


def side_corners(half, caps):
    """Mask of the corners of faces that are not caps."""
    return ~np.isin(corner_faces(half.face_offsets), caps)


def source_corner_of(mesh, face, vertex):
    """The corner of input `face` that uses input `vertex`."""
    start, stop = mesh.face_offsets[face], mesh.face_offsets[face + 1]
    return start + int(np.flatnonzero(mesh.corner_verts[start:stop] == vertex)[0])


@pytest.mark.parametrize("name", sorted(MESHES))
def test_affine_point_and_corner_fields_are_exact_at_every_vertex_and_corner(name):
    mesh = add_test_attributes(MESHES[name]())
    result = checked_slice(mesh, *PLANE)
    for half, _caps in halves(result):
        assert half.num_vertices > 0
        for field in ("test_point_float", "test_point_vector"):
            values = half.attributes[field].data
            assert values.dtype == np.float32
            np.testing.assert_allclose(values, affine_test_field(field, half.positions), rtol=1e-6, atol=1e-6)
        colors = half.attributes["test_corner_color"].data
        expected = affine_test_field("test_corner_color", half.positions[half.corner_verts])
        # cap corners continue the side face's value at their vertex, so the whole half matches
        np.testing.assert_allclose(colors, expected, rtol=1e-6, atol=1e-6)


def test_vertex_group_weights_are_interpolated_along_the_cut_edge():
    mesh = uv_sphere(16, 8)
    rng = np.random.default_rng(3)
    weights = rng.random(mesh.num_vertices).astype(np.float32)
    mesh.add_attribute("group", "POINT", weights, "FLOAT")
    result = checked_slice(mesh, *PLANE)
    for half, _ in halves(result):
        a, b, t = vertex_sources(mesh, half)
        expected = weights[a] + t * (weights[b].astype(np.float64) - weights[a])
        np.testing.assert_allclose(half.attributes["group"].data, expected, rtol=1e-6, atol=1e-7)
        assert np.any(a != b)
        assert half.attributes["group"].data.min() >= 0 and half.attributes["group"].data.max() <= 1


def test_uv_seams_survive_each_corner_interpolates_its_own_face():
    # The plane crosses the sphere's seam meridian (+X), where faces on either side
    # store u = 0 and u = 1 for the same vertices.
    mesh = tag_source_faces(uv_sphere(16, 8))
    uv = mesh.attributes["UVMap"].data
    result = checked_slice(mesh, (0.0, 0.0, 0.1), (0.2, 0.1, 1.0))
    seam_crossings = 0
    for half, caps in halves(result):
        a, b, t = vertex_sources(mesh, half)
        source = half.attributes["source_face"].data[corner_faces(half.face_offsets)]
        half_uv = half.attributes["UVMap"].data
        for c in np.flatnonzero(side_corners(half, caps)):
            v = half.corner_verts[c]
            ca = source_corner_of(mesh, source[c], a[v])
            cb = source_corner_of(mesh, source[c], b[v])
            np.testing.assert_allclose(half_uv[c], uv[ca] + t[v] * (uv[cb] - uv[ca]), atol=1e-6)
        # the crossing on a seam edge keeps a u = 0 corner and a u = 1 corner
        new = np.flatnonzero(a != b)
        for v in new:
            corners = np.flatnonzero((half.corner_verts == v) & side_corners(half, caps))
            u = half_uv[corners, 0]
            if u.min() < 1e-6 and u.max() > 1 - 1e-6:
                seam_crossings += 1
    assert seam_crossings == 2  # one per half


def test_face_attributes_are_copied_to_every_piece():
    mesh = tag_source_faces(add_test_attributes(c_prism()))
    mesh.add_attribute("face_weight", "FACE", np.linspace(1.0, 2.0, mesh.num_faces), "FLOAT")
    result = checked_slice(mesh, (0.3, 0.1, 0.0), (1.0, 0.3, 0.2))
    input_normals = face_normals_area_weighted(mesh)
    areas = np.zeros(mesh.num_faces)
    for half, caps in halves(result):
        not_cap = ~np.isin(np.arange(half.num_faces), caps)
        source = half.attributes["source_face"].data[not_cap]
        np.testing.assert_array_equal(
            half.attributes["test_face_int"].data[not_cap], mesh.attributes["test_face_int"].data[source]
        )
        np.testing.assert_array_equal(
            half.attributes["face_weight"].data[not_cap], mesh.attributes["face_weight"].data[source]
        )
        # the recorded source is right: every piece lies in its source face's plane
        normals = face_normals_area_weighted(half)[not_cap]
        unit = input_normals[source] / np.linalg.norm(input_normals[source], axis=1, keepdims=True)
        np.testing.assert_allclose(
            np.einsum("ij,ij->i", normals, unit), np.linalg.norm(normals, axis=1), rtol=1e-12, atol=1e-14
        )
        np.add.at(areas, source, face_area(half)[not_cap])
    np.testing.assert_allclose(areas, face_area(mesh), rtol=1e-12)


def test_edge_attributes_go_to_both_parts_of_a_split_edge_and_new_edges_get_zero():
    mesh = add_test_attributes(uv_sphere(12, 6))
    values = mesh.attributes["test_edge_float"].data
    edge_of = {tuple(sorted(e)): i for i, e in enumerate(mesh.edges.tolist())}
    result = checked_slice(mesh, *PLANE)
    split_parts = 0
    for half, _ in halves(result):
        a, b, _ = vertex_sources(mesh, half)
        half_values = half.attributes["test_edge_float"].data
        for k, (p, q) in enumerate(half.edges.tolist()):
            ends = {a[p], b[p]} | {a[q], b[q]}
            source = edge_of.get(tuple(sorted(ends))) if len(ends) == 2 else None
            if source is not None and (a[p] != b[p]) != (a[q] != b[q]):
                split_parts += 1  # one original end, one crossing: part of a cut edge
            assert half_values[k] == (values[source] if source is not None else 0.0)
    assert split_parts == 2 * result.crossings


def test_normals_are_renormalized_and_caps_get_their_own_normal():
    mesh = uv_sphere(16, 8)
    rng = np.random.default_rng(5)
    corner_normals = mesh.positions[mesh.corner_verts] + 0.3 * rng.normal(size=(mesh.num_corners, 3))
    corner_normals /= np.linalg.norm(corner_normals, axis=1, keepdims=True)
    mesh.add_attribute("custom_normal", "CORNER", corner_normals.astype(np.float32), "FLOAT_VECTOR", is_normal=True)
    point_normals = mesh.positions / np.linalg.norm(mesh.positions, axis=1, keepdims=True)
    mesh.add_attribute("point_normal", "POINT", point_normals.astype(np.float32), "FLOAT_VECTOR", is_normal=True)
    tag_source_faces(mesh)
    point, normal = PLANE
    unit = np.asarray(normal) / np.linalg.norm(normal)
    result = checked_slice(mesh, point, normal)
    for sign, (half, caps) in zip((1, -1), halves(result)):
        a, b, t = vertex_sources(mesh, half)
        for name in ("custom_normal", "point_normal"):
            values = half.attributes[name].data
            assert values.dtype == np.float32
            np.testing.assert_allclose(np.linalg.norm(values, axis=1), 1.0, atol=1e-6)
        blended = point_normals[a] + t[:, None] * (point_normals[b] - point_normals[a])
        blended /= np.linalg.norm(blended, axis=1, keepdims=True)
        np.testing.assert_allclose(half.attributes["point_normal"].data, blended, atol=1e-6)
        sides = side_corners(half, caps)
        source = half.attributes["source_face"].data[corner_faces(half.face_offsets)]
        values = half.attributes["custom_normal"].data
        for c in np.flatnonzero(sides):
            v = half.corner_verts[c]
            na = corner_normals[source_corner_of(mesh, source[c], a[v])]
            nb = corner_normals[source_corner_of(mesh, source[c], b[v])]
            blend = na + t[v] * (nb - na)
            np.testing.assert_allclose(values[c], blend / np.linalg.norm(blend), atol=1e-6)
        np.testing.assert_allclose(
            values[~sides], np.broadcast_to(-sign * unit, (np.count_nonzero(~sides), 3)), atol=1e-6
        )


def test_integers_and_booleans_come_from_the_nearer_end():
    mesh = add_test_attributes(uv_sphere(16, 8))
    rng = np.random.default_rng(9)
    labels = rng.integers(-50, 50, mesh.num_vertices).astype(np.int32)
    mesh.add_attribute("label", "POINT", labels, "INT")
    corner_flags = rng.integers(0, 100, mesh.num_corners).astype(np.int8)
    mesh.add_attribute("corner_flag", "CORNER", corner_flags, "INT8")
    tag_source_faces(mesh)
    result = checked_slice(mesh, *PLANE)
    flags = mesh.attributes["test_point_bool"].data
    for half, caps in halves(result):
        a, b, t = vertex_sources(mesh, half)
        assert np.all(np.abs(t[a != b] - 0.5) > 1e-6)  # no ties in this cut
        nearer = np.where(t < 0.5, a, b)
        np.testing.assert_array_equal(half.attributes["label"].data, labels[nearer])
        np.testing.assert_array_equal(half.attributes["test_point_bool"].data, flags[nearer])
        assert half.attributes["test_point_bool"].data.dtype == bool
        source = half.attributes["source_face"].data[corner_faces(half.face_offsets)]
        values = half.attributes["corner_flag"].data
        assert values.dtype == np.int8
        for c in np.flatnonzero(side_corners(half, caps)):
            v = half.corner_verts[c]
            assert values[c] == corner_flags[source_corner_of(mesh, source[c], nearer[v])]


def test_attributes_of_a_mesh_with_loose_parts_keep_their_lengths():
    base = cube()
    mesh = MeshData.from_pydata(base.positions.tolist() + [[3, 0, -1], [3, 0, 1]], base.faces(), edges=[(8, 9)])
    add_test_attributes(mesh)
    result = slice_mesh(mesh, (0.0, 0.0, 0.25), (0.0, 0.0, 1.0))
    for half, _ in halves(result):
        half.validate()
        for name, attr in half.attributes.items():
            assert attr.data.dtype == mesh.attributes[name].data.dtype
        np.testing.assert_allclose(
            half.attributes["test_point_float"].data,
            affine_test_field("test_point_float", half.positions),
            rtol=1e-6,
            atol=1e-6,
        )
