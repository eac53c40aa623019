"""What a cut does to faces, edges and vertices: whole faces kept as they are, crossed
faces split into real pieces (concave ones into several), crossings welded, and
vertices on the plane shared by both halves."""

import numpy as np
import pytest
from mesh_checks import checked_slice, face_area, non_simple_faces, tag_source_faces, vertex_sources

from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.primitives import c_prism, cube, cylinder, prism, torus, uv_sphere


def vertex_sides(mesh, point, normal):
    d = (mesh.positions - np.asarray(point, float)) @ (np.asarray(normal, float) / np.linalg.norm(normal))
    return np.sign(np.where(np.abs(d) < 1e-9, 0.0, d))


def cyclic_key(vertices):
    k = int(np.argmin(vertices))
    return tuple(vertices[k:]) + tuple(vertices[:k])


def comb(teeth=4):
    """An outline with `teeth` teeth pointing +Y (tips y = 1, notch bottoms y = 0, base y = -1)."""
    xs = np.linspace(-1.0, 1.0, 2 * teeth)
    outline = [(-1.0, -1.0), (1.0, -1.0)]
    for k in range(teeth):
        right, left = xs[2 * (teeth - k) - 1], xs[2 * (teeth - k) - 2]
        outline += [(right, 0.0), (right, 1.0), (left, 1.0), (left, 0.0)]
    return np.array(outline)


CLOSED_CASES = [
    ("cube_oblique", cube, (0.1, 0.2, 0.3), (1.0, 2.0, 3.0)),
    ("sphere_tilted", lambda: uv_sphere(24, 12), (0.0, 0.0, 0.1), (0.3, 0.2, 1.0)),
    ("cylinder_lengthwise", lambda: cylinder(12), (0.05, 0.0, 0.0), (1.0, 0.1, 0.0)),
    ("c_prism_across_arms", c_prism, (0.4, 0.0, 0.0), (1.0, 0.05, 0.02)),
    ("torus_tilted", lambda: torus(24, 8), (0.0, 0.0, 0.03), (0.1, 0.0, 1.0)),
]


@pytest.mark.parametrize("name, factory, point, normal", CLOSED_CASES, ids=[c[0] for c in CLOSED_CASES])
def test_faces_off_the_plane_are_kept_whole(name, factory, point, normal):
    mesh = tag_source_faces(factory())
    result = checked_slice(mesh, point, normal)
    sides = vertex_sides(mesh, point, normal)
    for sign, half, caps in ((1, result.upper, result.upper_cap_faces), (-1, result.lower, result.lower_cap_faces)):
        index_of = {tuple(p): i for i, p in enumerate(half.positions.tolist())}
        half_faces = {cyclic_key(f) for f in half.faces()}
        not_cap = np.ones(half.num_faces, dtype=bool)
        not_cap[caps] = False
        source = half.attributes["source_face"].data[not_cap]
        whole = [i for i, f in enumerate(mesh.faces()) if np.all(sides[f] == sign)]
        for i in whole:
            face = mesh.faces()[i]
            mapped = [index_of[tuple(p)] for p in mesh.positions[face].tolist()]
            assert cyclic_key(mapped) in half_faces
            assert np.count_nonzero(source == i) == 1
        crossed = [i for i, f in enumerate(mesh.faces()) if sides[f].max() > 0 and sides[f].min() < 0]
        # Nothing but whole faces, pieces of crossed faces and the caps.
        assert np.isin(source, whole + crossed).all()
        assert half.num_faces == len(whole) + np.count_nonzero(np.isin(source, crossed)) + len(caps)


def test_quads_stay_quads_and_crossed_quads_split_into_polygons_not_triangles():
    # x + y = 0.5 crosses the cube's top and bottom near the (1, 1) corner and the
    # x = 1 and y = 1 faces across two opposite edges.
    mesh = cube()
    result = checked_slice(mesh, (0.25, 0.25, 0.0), (1.0, 1.0, 0.0))
    upper_sizes = np.sort(result.upper.face_sizes)
    lower_sizes = np.sort(result.lower.face_sizes)
    # upper: two corner triangles, two quad pieces, a quad cap
    np.testing.assert_array_equal(upper_sizes, [3, 3, 4, 4, 4])
    # lower: two pentagons, two quad pieces, two whole quads, a quad cap
    np.testing.assert_array_equal(lower_sizes, [4, 4, 4, 4, 4, 5, 5])


def test_ngon_faces_stay_ngons():
    mesh = cylinder(16)  # two 16-gon caps
    result = checked_slice(mesh, (0.0, 0.0, 0.5), (0.0, 0.0, 1.0))
    assert np.count_nonzero(result.upper.face_sizes == 16) == 2  # the top and the new cap
    assert np.count_nonzero(result.lower.face_sizes == 16) == 2
    assert np.count_nonzero(result.upper.face_sizes == 4) == 16


COMB_CUTS = [
    ("across_the_teeth", (0.0, 0.5, 0.0), (0.0, 1.0, 0.0), 4, 1),
    ("slanted_across_the_teeth", (0.0, 0.5, 0.0), (0.15, 1.0, 0.0), 4, 1),
    ("through_the_notch_bottoms", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 4, 1),
    ("through_the_tips", (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), 1, 0),
    ("zig_zag_diagonal", (0.0, 0.0, 0.0), (-0.5, 1.0, 0.0), 3, 1),
]


@pytest.mark.parametrize("name, point, normal, upper_pieces, lower_pieces", COMB_CUTS, ids=[c[0] for c in COMB_CUTS])
def test_concave_face_crossed_many_times_splits_into_simple_pieces_that_add_up(
    name, point, normal, upper_pieces, lower_pieces
):
    mesh = tag_source_faces(prism(comb(4), 1.0))
    top = 0  # prism(): face 0 is the +Z outline
    result = checked_slice(mesh, point, normal)
    n = np.asarray(normal) / np.linalg.norm(normal)
    piece_area = 0.0
    counts = {}
    for sign, half in ((1, result.upper), (-1, result.lower)):
        pieces = np.flatnonzero(half.attributes["source_face"].data == top)
        pieces = pieces[~np.isin(pieces, result.upper_cap_faces if sign > 0 else result.lower_cap_faces)]
        counts[sign] = len(pieces)
        assert len(non_simple_faces(half, pieces)) == 0
        for f in pieces:
            d = (half.positions[half.faces()[f]] - point) @ n
            assert np.all(sign * d >= -1e-12)
        piece_area += face_area(half)[pieces].sum()
    assert piece_area == pytest.approx(face_area(mesh)[top], rel=1e-12)
    assert (counts[1], counts[-1]) == (upper_pieces, lower_pieces)


def test_crossings_are_made_once_per_edge_and_welded():
    mesh = uv_sphere(16, 8)
    point, normal = (0.0, 0.05, 0.1), (0.2, 0.3, 1.0)
    result = checked_slice(mesh, point, normal)
    sides = vertex_sides(mesh, point, normal)
    cut_edges = np.flatnonzero((sides[mesh.edges].max(axis=1) > 0) & (sides[mesh.edges].min(axis=1) < 0))
    assert result.crossings == len(cut_edges) > 0
    assert np.count_nonzero(sides == 0) == 0
    assert result.upper.num_vertices == np.count_nonzero(sides > 0) + result.crossings
    assert result.lower.num_vertices == np.count_nonzero(sides < 0) + result.crossings
    # The same crossing points on both sides, one per cut edge.
    a_up, b_up, _ = vertex_sources(mesh, result.upper)
    a_lo, b_lo, _ = vertex_sources(mesh, result.lower)
    new_up = np.sort(np.stack([a_up, b_up], 1)[a_up != b_up], axis=1)
    new_lo = np.sort(np.stack([a_lo, b_lo], 1)[a_lo != b_lo], axis=1)
    expected = np.sort(mesh.edges[cut_edges], axis=1)
    for new in (new_up, new_lo):
        assert len(np.unique(new, axis=0)) == len(new) == len(cut_edges)
        np.testing.assert_array_equal(np.unique(new, axis=0), np.unique(expected, axis=0))
    up_points = result.upper.positions[a_up != b_up]
    lo_points = result.lower.positions[a_lo != b_lo]
    np.testing.assert_array_equal(np.unique(up_points, axis=0), np.unique(lo_points, axis=0))


def test_uv_sphere_cut_at_its_equator_shares_the_equator_vertices():
    segments, rings = 32, 16
    mesh = uv_sphere(segments, rings)
    result = checked_slice(mesh, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert result.crossings == 0
    half_rings = rings // 2
    for half, caps in ((result.upper, result.upper_cap_faces), (result.lower, result.lower_cap_faces)):
        assert half.num_vertices == 1 + half_rings * segments
        equator = np.abs(half.positions[:, 2]) < 1e-12
        assert np.count_nonzero(equator) == segments
        assert half.face_sizes[caps].tolist() == [segments]
        polygon_area = 0.5 * segments * np.sin(2 * np.pi / segments)
        assert face_area(half)[caps].sum() == pytest.approx(polygon_area, rel=1e-12)
    np.testing.assert_array_equal(
        np.unique(result.upper.positions[np.abs(result.upper.positions[:, 2]) < 1e-12], axis=0),
        np.unique(result.lower.positions[np.abs(result.lower.positions[:, 2]) < 1e-12], axis=0),
    )


def test_cube_cut_through_a_diagonal_pair_of_edges():
    mesh = cube()
    result = checked_slice(mesh, (0.0, 0.0, 0.0), (1.0, -1.0, 0.0))
    assert result.crossings == 0
    for half, caps in ((result.upper, result.upper_cap_faces), (result.lower, result.lower_cap_faces)):
        # a triangular prism: two triangles from the split top and bottom, two whole quads, the cap
        assert half.num_vertices == 6
        np.testing.assert_array_equal(np.sort(half.face_sizes), [3, 3, 4, 4, 4])
        assert face_area(half)[caps].sum() == pytest.approx(2 * 2 * np.sqrt(2), rel=1e-12)


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e4])
def test_vertices_within_the_relative_tolerance_count_as_on_the_plane(scale):
    mesh = uv_sphere(16, 8, radius=scale)
    size = 2 * scale
    near = checked_slice(mesh, (0.0, 0.0, 0.4e-6 * size), (0.0, 0.0, 1.0))
    assert near.crossings == 0
    assert near.upper.num_vertices == near.lower.num_vertices == 1 + 4 * 16
    off = checked_slice(mesh, (0.0, 0.0, 1e-4 * size), (0.0, 0.0, 1.0))
    assert off.crossings == 16


def test_plane_along_a_concave_faces_edge_keeps_both_halves_closed():
    # x = -0.5 runs along the C's inner wall: the wall face lies in the plane and the
    # C's outline touches the plane along that wall's edges from the lower side.
    mesh = tag_source_faces(c_prism())
    result = checked_slice(mesh, (-0.5, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert result.upper.num_faces == 12  # two arms of 6 faces each
    assert len(result.upper_cap_faces) == 2
    outline_pieces = {}
    for name, half, caps in (
        ("upper", result.upper, result.upper_cap_faces),
        ("lower", result.lower, result.lower_cap_faces),
    ):
        pieces = np.flatnonzero(np.isin(half.attributes["source_face"].data, [0, 1]))  # prism(): top, bottom
        outline_pieces[name] = pieces[~np.isin(pieces, caps)]
        assert len(non_simple_faces(half, outline_pieces[name])) == 0
    # each arm gets its own piece of the top and of the bottom; the back wall one of each,
    # with the wall's corners on its edge so that it meets the wall face
    assert len(outline_pieces["upper"]) == 4
    assert result.lower.face_sizes[outline_pieces["lower"]].tolist() == [6, 6]


def test_a_loose_edge_crossing_the_plane_is_split_between_the_halves():
    mesh = MeshData.from_pydata(
        cube().positions.tolist() + [[3, 0, -1], [3, 0, 1], [0, 0, 5], [0, 0, -5], [3, 3, 0], [4, 3, 0], [5, 5, 0]],
        cube().faces(),
        edges=[(8, 9), (12, 13)],
    )
    mesh.add_attribute("weight", "POINT", np.linspace(0.0, 1.0, mesh.num_vertices), "FLOAT")
    result = slice_mesh(mesh, (0.0, 0.0, 0.5), (0.0, 0.0, 1.0))
    assert result.crossings == 4 + 1
    for half, kept_end, loose_vertex in ((result.upper, [3, 0, 1], [0, 0, 5]), (result.lower, [3, 0, -1], [0, 0, -5])):
        positions = half.positions.tolist()
        used = np.zeros(half.num_edges, dtype=bool)
        used[half.corner_edges] = True
        loose = {tuple(sorted(map(tuple, half.positions[e].tolist()))) for e in half.edges[~used]}
        assert tuple(sorted([tuple(map(float, kept_end)), (3.0, 0.0, 0.5)])) in loose
        assert loose_vertex in positions
        assert (-np.array(loose_vertex)).tolist() not in positions
        # the on-plane loose vertex and loose edge lie at z = 0, below the plane: lower only
        assert ([3.0, 3.0, 0.0] in positions) == (half is result.lower)
        new = positions.index([3.0, 0.0, 0.5])
        weight = mesh.attributes["weight"].data
        assert half.attributes["weight"].data[new] == pytest.approx(0.25 * weight[8] + 0.75 * weight[9])


def test_loose_vertices_and_edges_on_the_plane_go_to_both_halves():
    base = cube()
    mesh = MeshData.from_pydata(
        base.positions.tolist() + [[3, 3, 0], [4, 3, 0], [5, 5, 0]], base.faces(), edges=[(8, 9)]
    )
    result = checked_slice(mesh, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    for half in (result.upper, result.lower):
        positions = half.positions.tolist()
        assert [3.0, 3.0, 0.0] in positions and [5.0, 5.0, 0.0] in positions
        used = np.zeros(half.num_edges, dtype=bool)
        used[half.corner_edges] = True
        assert sorted(half.positions[half.edges[~used]].reshape(-1, 3).tolist()) == [[3.0, 3.0, 0.0], [4.0, 3.0, 0.0]]
