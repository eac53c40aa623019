"""Caps: concave sections, holes, shells in shells, orientation, material, boundary edges,
UVs and their frame, and re-cutting capped halves."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mesh_checks import (
    boundary_edge_count,
    checked_slice,
    edges_match_faces,
    face_area,
    face_normals_area_weighted,
    halves,
    has_duplicate_vertices,
    is_closed_manifold,
    nudged_duplicates,
    open_edges_by_position,
    signed_volume,
    slice_problems,
    unwelded,
)
from strategies import triangulated

from blade_slice.core.mesh.mass import mass_properties
from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.ragged import corner_faces
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.meshes import add_test_attributes, affine_test_field, moved, shell_in_shell
from tests.support.primitives import c_prism, cube, cylinder, flip_faces, join_meshes, prism, torus, uv_sphere


def cap_area(half, caps):
    return float(face_area(half)[caps].sum())


def regular_polygon_area(sides, radius):
    return 0.5 * sides * radius**2 * np.sin(2 * np.pi / sides)


def with_uv_map(mesh):
    mesh.add_attribute("UVMap", "CORNER", np.zeros((mesh.num_corners, 2), np.float32), "FLOAT2")
    return mesh


def shoelace(points_2d):
    x, y = points_2d[:, 0], points_2d[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def cut_points(mesh, z):
    """Where the mesh's edges cross the plane at height z (none of its vertices on it)."""
    p, q = mesh.positions[mesh.edges[:, 0]], mesh.positions[mesh.edges[:, 1]]
    crossing = (p[:, 2] - z) * (q[:, 2] - z) < 0
    p, q = p[crossing], q[crossing]
    t = (z - p[:, 2]) / (q[:, 2] - p[:, 2])
    return p + t[:, None] * (q - p)


def polygon_around_axis_area(points):
    """Area of the polygon through `points` in the XY plane, ordered by angle (a star-shaped ring)."""
    order = np.argsort(np.arctan2(points[:, 1], points[:, 0]))
    return abs(shoelace(points[order, :2]))


def winding_number_around_z_axis(points):
    angles = np.arctan2(points[:, 1], points[:, 0])
    turns = np.diff(np.append(angles, angles[0]))
    return int(round(np.sum((turns + np.pi) % (2 * np.pi) - np.pi) / (2 * np.pi)))


# -- shapes of the cross-section ----------------------------------------------------


def test_cube_axis_cut_caps_a_square_of_area_four():
    result = checked_slice(cube(), (0.0, 0.0, 0.3), (0.0, 0.0, 1.0))
    for half, caps in halves(result):
        assert half.face_sizes[caps].tolist() == [4]
        assert cap_area(half, caps) == 4.0
    assert result.cap_loops == 1 and result.open_chains == 0


def test_oblique_cube_cut_caps_the_hexagonal_section():
    # the plane x + y + z = 0 cuts the cube [-1, 1]^3 in a regular hexagon of side sqrt(2)
    result = checked_slice(cube(), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    for half, caps in halves(result):
        assert half.face_sizes[caps].tolist() == [6]
        assert cap_area(half, caps) == pytest.approx(3 * np.sqrt(3) / 2 * 2, rel=1e-12)


def test_sphere_cap_matches_the_polygon_of_its_cut_points():
    mesh = uv_sphere(32, 16)
    z = 0.37
    result = checked_slice(mesh, (0.0, 0.0, z), (0.0, 0.0, 1.0))
    expected = polygon_around_axis_area(cut_points(mesh, z))
    for half, caps in halves(result):
        assert cap_area(half, caps) == pytest.approx(expected, rel=1e-12)


def test_concave_c_section_is_one_concave_cap():
    mesh = c_prism()  # width 2, height 2, thickness 0.5, gap 1: section area 4 - 1.5 * 1
    result = checked_slice(mesh, (0.0, 0.0, 0.1), (0.0, 0.0, 1.0))
    for half, caps in halves(result):
        assert half.face_sizes[caps].tolist() == [8]
        assert cap_area(half, caps) == pytest.approx(2.5, rel=1e-12)


def test_cut_across_both_arms_of_the_c_gives_two_caps():
    result = checked_slice(c_prism(), (0.4, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert result.cap_loops == 2
    for half, caps in halves(result):
        assert len(caps) == 2
        np.testing.assert_allclose(face_area(half)[caps], [0.5, 0.5], rtol=1e-12)


def test_torus_cut_through_its_ring_plane_caps_an_annulus():
    major, minor, big, small = 48, 12, 1.0, 0.25
    mesh = torus(major, minor, big, small)
    result = checked_slice(mesh, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    # the plane holds the tube's outermost and innermost rings of vertices
    expected = regular_polygon_area(major, big + small) - regular_polygon_area(major, big - small)
    assert result.cap_loops == 2
    for half, caps in halves(result):
        assert cap_area(half, caps) == pytest.approx(expected, rel=1e-12)
        assert len(caps) >= 2  # a region with a hole is split into hole-free faces
        for face in caps:
            assert winding_number_around_z_axis(half.positions[half.faces()[face]]) == 0  # none covers the hole


def test_torus_cut_off_its_vertices_matches_the_annulus_of_its_cut_points():
    mesh = torus(40, 10, 1.0, 0.3)
    z = 0.11
    result = checked_slice(mesh, (0.0, 0.0, z), (0.0, 0.0, 1.0))
    points = cut_points(mesh, z)
    radius = np.hypot(points[:, 0], points[:, 1])
    expected = polygon_around_axis_area(points[radius > 1]) - polygon_around_axis_area(points[radius < 1])
    for half, caps in halves(result):
        assert cap_area(half, caps) == pytest.approx(expected, rel=1e-12)


def test_torus_cut_across_its_ring_caps_two_discs():
    major, minor, small = 48, 12, 0.25
    result = checked_slice(torus(major, minor, 1.0, small), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert result.cap_loops == 2
    for half, caps in halves(result):
        assert half.face_sizes[caps].tolist() == [minor, minor]
        np.testing.assert_allclose(face_area(half)[caps], regular_polygon_area(minor, small), rtol=1e-12)


def test_annulus_whose_bridge_runs_along_an_edge_the_half_has_on_the_plane_is_bridged_elsewhere():
    # A triangulated torus cut along one of its diagonals: both triangles at the diagonal lie above the plane,
    # so the upper half touches its cap along that edge, just where the hole's rightmost bridge would run.
    # The bridge starts at the hole's next corner instead; a hole with one bridge became a face of its own,
    # facing into the half (found by Hypothesis).
    mesh = triangulated(torus(6, 5, 1.0, 0.5))
    a, b = mesh.positions[16], mesh.positions[17]
    normal = np.cross(b - a, (0.0, 1.0, 0.0))
    assert [sorted(e) for e in mesh.edges.tolist()].count([16, 17]) == 1
    result = checked_slice(mesh, a, normal)
    assert result.cap_loops == 2
    areas = [cap_area(half, caps) for half, caps in halves(result)]
    assert areas[0] == pytest.approx(areas[1], rel=1e-12)
    for sign, (half, caps) in zip((1, -1), halves(result)):
        assert len(caps) >= 2
        vectors = face_normals_area_weighted(half)[caps]
        assert (vectors @ (-sign * normal) > 0).all()
        assert is_closed_manifold(half)


@pytest.mark.parametrize("shape", ["BOX", "SPHERE"])
def test_shell_in_a_shell_caps_an_annulus(shape):
    mesh = shell_in_shell(3.0, 1.0, shape, 16, 8)
    result = checked_slice(mesh, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    if shape == "BOX":
        expected = 3.0**2 - 1.0**2
    else:
        expected = regular_polygon_area(16, 1.5) - regular_polygon_area(16, 0.5)
    assert result.cap_loops == 2
    for half, caps in halves(result):
        assert cap_area(half, caps) == pytest.approx(expected, rel=1e-12)
        assert signed_volume(half) == pytest.approx(signed_volume(mesh) / 2, rel=1e-12)


def test_island_inside_a_hole_gets_its_own_cap():
    mesh = join_meshes(cube(4.0), flip_faces(cube(2.5)), cube(1.0))
    result = checked_slice(mesh, (0.0, 0.0, 0.2), (0.0, 0.0, 1.0))
    assert result.cap_loops == 3
    for half, caps in halves(result):
        areas = face_area(half)[caps]
        assert areas.sum() == pytest.approx(16 - 6.25 + 1, rel=1e-12)
        assert np.count_nonzero(np.isclose(areas, 1.0, rtol=1e-12)) == 1  # the island
    volumes = [mass_properties(h).volume for h in (result.upper, result.lower)]
    assert sum(volumes) == pytest.approx(64 - 15.625 + 1, rel=1e-12)


def test_several_holes_side_by_side_are_bridged_without_duplicate_edges():
    hole = flip_faces(uv_sphere(8, 4, 0.45))
    mesh = join_meshes(
        with_uv_map(cube(4.0)),
        moved(hole, [-1, 0, 0]),
        moved(hole, [1, 0, 0]),
        moved(hole, [0, 1.1, 0]),
        moved(hole, [0, -1.1, 0]),
    )
    for point, normal in (((0, 0, 0), (0, 0, 1)), ((0, 0, 0.05), (0.02, 0.05, 1))):
        result = checked_slice(mesh, point, normal)
        assert result.cap_loops == 5


# -- orientation, material, boundary -------------------------------------------------


@pytest.mark.parametrize("normal", [(0, 0, 1), (0, 0, -1), (1, 2, -0.5)])
def test_both_caps_face_out_of_their_half(normal):
    result = checked_slice(uv_sphere(16, 8), (0.1, 0.0, 0.0), normal)
    unit = np.asarray(normal, float) / np.linalg.norm(normal)
    for sign, (half, caps) in zip((1, -1), halves(result)):
        vectors = face_normals_area_weighted(half)[caps]
        np.testing.assert_allclose(
            vectors / np.linalg.norm(vectors, axis=1, keepdims=True),
            np.broadcast_to(-sign * unit, vectors.shape),
            atol=1e-12,
        )
        assert signed_volume(half) > 0


@pytest.mark.parametrize("factory", [lambda: uv_sphere(16, 8), lambda: shell_in_shell(3.0, 1.0)])
def test_inside_out_mesh_gets_caps_that_keep_its_orientation(factory):
    outward = factory()
    result = slice_mesh(flip_faces(outward), (0.0, 0.0, 0.2), (0.0, 0.1, 1.0))
    reference = slice_mesh(outward, (0.0, 0.0, 0.2), (0.0, 0.1, 1.0))
    for (half, caps), (expected, expected_caps) in zip(halves(result), halves(reference)):
        assert is_closed_manifold(half)
        assert signed_volume(half) == pytest.approx(-signed_volume(expected), rel=1e-12)
        assert cap_area(half, caps) == pytest.approx(cap_area(expected, expected_caps), rel=1e-12)


def test_cap_faces_get_the_cap_material_and_other_faces_keep_theirs():
    mesh = cube()
    mesh.add_attribute("material_index", "FACE", np.arange(6, dtype=np.int32) % 3, "INT")
    result = checked_slice(mesh, (0.0, 0.0, 0.3), (0.0, 0.2, 1.0), cap_material_index=7)
    for half, caps in halves(result):
        material = half.attributes["material_index"].data
        assert material[caps].tolist() == [7] * len(caps)
        others = np.delete(material, caps)
        assert set(others.tolist()) <= {0, 1, 2}


def test_cap_material_is_added_when_the_mesh_has_none():
    result = checked_slice(cube(), (0.0, 0.0, 0.3), (0.0, 0.0, 1.0), cap_material_index=2)
    for half, caps in halves(result):
        material = half.attributes["material_index"].data
        assert material[caps].tolist() == [2]
        assert np.delete(material, caps).tolist() == [0] * (half.num_faces - 1)


@pytest.mark.parametrize(
    "mesh_factory, loops", [(cube, 1), (lambda: shell_in_shell(3.0, 1.0), 2), (lambda: torus(24, 8), 2)]
)
def test_cap_edges_are_the_edges_between_cap_and_side_faces(mesh_factory, loops):
    mesh = mesh_factory()
    result = checked_slice(mesh, (0.0, 0.0, 0.05), (0.05, 0.0, 1.0))
    assert result.cap_loops == loops
    for half, caps, reported in (
        (result.upper, result.upper_cap_faces, result.upper_cap_edges),
        (result.lower, result.lower_cap_faces, result.lower_cap_edges),
    ):
        is_cap_corner = np.isin(corner_faces(half.face_offsets), caps)
        between = np.intersect1d(half.corner_edges[is_cap_corner], half.corner_edges[~is_cap_corner])
        np.testing.assert_array_equal(np.sort(reported), between)
        # every such edge runs along the cut
        distance = (half.positions[half.edges[reported]] - [0, 0, 0.05]) @ (np.array([0.05, 0, 1]) / np.hypot(0.05, 1))
        assert np.abs(distance).max() < 1e-12


def test_no_caps_when_capping_is_off():
    mesh = uv_sphere(16, 8)
    capped = slice_mesh(mesh, (0.0, 0.0, 0.1), (0.0, 0.0, 1.0))
    result = slice_mesh(mesh, (0.0, 0.0, 0.1), (0.0, 0.0, 1.0), cap=False)
    assert len(result.upper_cap_faces) == len(result.lower_cap_faces) == 0
    assert len(result.upper_cap_edges) == len(result.lower_cap_edges) == 0
    assert slice_problems(mesh, result, (0, 0, 0.1), (0, 0, 1), closed=False) == []
    for open_half, closed_half, caps in (
        (result.upper, capped.upper, capped.upper_cap_faces),
        (result.lower, capped.lower, capped.lower_cap_faces),
    ):
        assert open_half.num_faces == closed_half.num_faces - len(caps)
        assert boundary_edge_count(open_half) == result.crossings


# -- cap UVs -------------------------------------------------------------------------


def cap_uvs(half, caps, name="UVMap"):
    corners = np.flatnonzero(np.isin(corner_faces(half.face_offsets), caps))
    return half.positions[half.corner_verts[corners]], half.attributes[name].data[corners].astype(np.float64)


def in_plane_map(points, uvs, normal):
    """The 2x2 linear part of uv as a function of position, in a fixed basis of the plane."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(normal, [0.3, 0.5, 0.7])
    a /= np.linalg.norm(a)
    basis = np.stack([a, np.cross(normal, a)], axis=1)
    coords = np.column_stack([points @ basis, np.ones(len(points))])
    solution, *_ = np.linalg.lstsq(coords, uvs, rcond=None)
    np.testing.assert_allclose(coords @ solution, uvs, atol=1e-5)  # the projection is affine
    return solution[:2]


def test_bounds_cap_uvs_fill_zero_to_one_along_the_longer_side_in_every_uv_map():
    mesh = uv_sphere(16, 8)
    mesh.add_attribute("second", "CORNER", np.full((mesh.num_corners, 2), 0.5, np.float32), "FLOAT2")
    point, normal = (0.0, 0.2, 0.1), (0.3, 1.0, 0.2)
    bounds = checked_slice(mesh, point, normal, cap_uv="BOUNDS")
    world = checked_slice(mesh, point, normal, cap_uv="WORLD")
    for (half, caps), (world_half, world_caps) in zip(halves(bounds), halves(world)):
        _, world_uv = cap_uvs(world_half, world_caps)
        world_extent = np.ptp(world_uv, axis=0)
        for name in ("UVMap", "second"):
            _, uv = cap_uvs(half, caps, name)
            np.testing.assert_allclose(uv.min(axis=0), [0, 0], atol=1e-7)
            assert uv.max() == pytest.approx(1.0, abs=1e-7)
            # the same projection as WORLD, scaled and moved: the cap's shape is kept
            np.testing.assert_allclose(uv, (world_uv - world_uv.min(axis=0)) / world_extent.max(), atol=1e-6)
        # side faces keep their own UVs
        side = ~np.isin(corner_faces(half.face_offsets), caps)
        assert np.all(half.attributes["second"].data[side] == 0.5)


def test_bounds_cap_uvs_of_a_long_cap_keep_its_aspect_ratio():
    mesh = prism(np.array([[-5.0, -0.5], [5.0, -0.5], [5.0, 0.5], [-5.0, 0.5]]), 2.0)  # a 10 x 1 x 2 bar
    mesh.add_attribute("UVMap", "CORNER", np.zeros((mesh.num_corners, 2), np.float32), "FLOAT2")
    result = checked_slice(mesh, (0.0, 0.0, 0.3), (0.0, 0.0, 1.0), cap_uv="BOUNDS")
    for half, caps in halves(result):
        points, uv = cap_uvs(half, caps)
        np.testing.assert_allclose(sorted(np.ptp(uv, axis=0)), [0.1, 1.0], atol=1e-6)
        linear = in_plane_map(points, uv, (0, 0, 1))
        np.testing.assert_allclose(linear.T @ linear, np.eye(2) / 100, atol=1e-8)  # a similarity: no stretch


def uv_triangles(mesh, name, faces=None):
    """The UV triangles of `faces` (default all), each face fanned from its first corner: (T, 3, 2)."""
    faces = np.arange(mesh.num_faces) if faces is None else np.asarray(faces)
    uv = mesh.attributes[name].data.astype(np.float64)
    triangles = []
    for f in faces.tolist():
        corners = np.arange(mesh.face_offsets[f], mesh.face_offsets[f + 1])
        triangles += [uv[[corners[0], corners[k], corners[k + 1]]] for k in range(1, len(corners) - 1)]
    return np.array(triangles).reshape(-1, 3, 2)


def uv_overlap_area(first, second, samples=20000, seed=0):
    """Area of UV space covered by a triangle of `first` and one of `second` (Monte Carlo in 0..1)."""
    points = np.random.default_rng(seed).random((samples, 2))

    def covered(triangles):
        inside = np.zeros(len(points), dtype=bool)
        for a, b, c in triangles:
            d = [
                (q[0] - p[0]) * (points[:, 1] - p[1]) - (q[1] - p[1]) * (points[:, 0] - p[0])
                for p, q in ((a, b), (b, c), (c, a))
            ]
            inside |= ((d[0] > 0) & (d[1] > 0) & (d[2] > 0)) | ((d[0] < 0) & (d[1] < 0) & (d[2] < 0))
        return inside

    return float(np.count_nonzero(covered(first) & covered(second))) / samples


def lightmapped(mesh):
    """`mesh` with a second UV map, "Lightmap": every face its own small square of a grid, no overlaps."""
    side = int(np.ceil(np.sqrt(mesh.num_faces)))
    cell = 1.0 / side
    uv = np.zeros((mesh.num_corners, 2))
    for f in range(mesh.num_faces):
        corners = np.arange(mesh.face_offsets[f], mesh.face_offsets[f + 1])
        angles = 2 * np.pi * np.arange(len(corners)) / len(corners)
        centre = (np.array([f % side, f // side]) + 0.5) * cell
        uv[corners] = centre + 0.4 * cell * np.column_stack([np.cos(angles), np.sin(angles)])
    mesh.add_attribute("Lightmap", "CORNER", uv.astype(np.float32), "FLOAT2")
    return mesh


def test_only_the_named_uv_maps_get_the_cap_projection_and_a_lightmap_keeps_no_overlap():
    mesh = lightmapped(uv_sphere(16, 8))
    assert uv_overlap_area(uv_triangles(mesh, "Lightmap")[::2], uv_triangles(mesh, "Lightmap")[1::2]) == 0
    point, normal = (0.0, 0.1, 0.2), (0.2, 0.3, 1.0)
    result = checked_slice(mesh, point, normal, cap_uv="BOUNDS", cap_uv_maps=["UVMap"])
    everything = checked_slice(mesh, point, normal, cap_uv="BOUNDS")
    for (half, caps), (all_half, all_caps) in zip(halves(result), halves(everything)):
        np.testing.assert_array_equal(cap_uvs(half, caps)[1], cap_uvs(all_half, all_caps)[1])
        sides = np.setdiff1d(np.arange(half.num_faces), caps)
        # the lightmap's cap faces cover no area, so overlap nothing
        assert uv_overlap_area(uv_triangles(half, "Lightmap", caps), uv_triangles(half, "Lightmap", sides)) == 0
        assert np.abs([shoelace(t) for t in uv_triangles(half, "Lightmap", caps)]).max() == 0
        # and lie on the side's islands, at a side corner's UV at the cap's outline
        is_cap = np.isin(corner_faces(half.face_offsets), caps)
        lightmap = half.attributes["Lightmap"].data
        side_uvs = {tuple(uv) for uv in lightmap[~is_cap].tolist()}
        assert all(tuple(uv) in side_uvs for uv in lightmap[is_cap].tolist())
        # projected into every map, the caps overlap the lightmap's islands
        all_sides = np.setdiff1d(np.arange(all_half.num_faces), all_caps)
        assert (
            uv_overlap_area(uv_triangles(all_half, "Lightmap", all_caps), uv_triangles(all_half, "Lightmap", all_sides))
            > 0
        )


def test_cap_uv_maps_must_name_uv_maps_of_the_mesh():
    with pytest.raises(ValueError, match=r"cap_uv_maps names \['Lightmap'\]"):
        slice_mesh(uv_sphere(8, 4), (0, 0, 0.1), (0, 0, 1), cap_uv_maps=["Lightmap"])


def test_world_cap_uvs_are_an_isometry_scaled_by_the_uv_size():
    mesh = torus(24, 8)
    normal = (0.2, 0.1, 1.0)
    one = checked_slice(mesh, (0.0, 0.0, 0.05), normal, cap_uv="WORLD", cap_uv_size=1.0)
    big = checked_slice(mesh, (0.0, 0.0, 0.05), normal, cap_uv="WORLD", cap_uv_size=2.5)
    for (half, caps), (big_half, big_caps) in zip(halves(one), halves(big)):
        points, uv = cap_uvs(half, caps)
        _, big_uv = cap_uvs(big_half, big_caps)
        np.testing.assert_allclose(big_uv, uv / 2.5, atol=1e-6)
        linear = in_plane_map(points, uv, normal)
        np.testing.assert_allclose(linear.T @ linear, np.eye(2), atol=1e-6)  # lengths and angles kept


def test_cap_uvs_are_not_mirrored():
    result = checked_slice(uv_sphere(16, 8), (0.0, 0.0, 0.1), (0.2, -0.4, 1.0), cap_uv="WORLD")
    for half, caps in halves(result):
        for face in caps:
            corners = np.arange(half.face_offsets[face], half.face_offsets[face + 1])
            assert shoelace(half.attributes["UVMap"].data[corners].astype(np.float64)) > 0


def test_same_normal_on_different_meshes_gives_the_same_projection():
    normal = (0.3, -0.2, 1.0)
    maps = []
    for mesh, point in (
        (with_uv_map(cube()), (0.0, 0.0, 0.3)),
        (uv_sphere(16, 8, 0.7), (0.1, 0.2, -0.2)),
        (moved(torus(24, 8), [5, -3, 2]), (5.0, -3.0, 2.05)),
    ):
        result = checked_slice(mesh, point, normal, cap_uv="WORLD")
        for half, caps in halves(result):
            maps.append(in_plane_map(*cap_uvs(half, caps), normal))
    for m in maps[2::2]:
        np.testing.assert_allclose(m, maps[0], atol=1e-6)  # all upper caps
    for m in maps[3::2]:
        np.testing.assert_allclose(m, maps[1], atol=1e-6)  # all lower caps


def test_uv_matrix_projects_caps_in_world_space():
    # Cutting an object with its world matrix gives the caps the UVs of cutting the
    # mesh placed in the world, so fragments of one object share one projection.
    rotation, _ = np.linalg.qr(np.random.default_rng(2).normal(size=(3, 3)))
    matrix = np.eye(4)
    matrix[:3, :3] = rotation * 1.5
    matrix[:3, 3] = [1.0, -2.0, 0.5]
    local_point, local_normal = np.array([0.1, 0.0, 0.2]), np.array([0.2, 0.3, 1.0])
    mesh = uv_sphere(16, 8)
    world_mesh = MeshData(
        mesh.positions @ matrix[:3, :3].T + matrix[:3, 3],
        mesh.corner_verts,
        mesh.face_offsets,
        mesh.edges,
        mesh.corner_edges,
        dict(mesh.attributes),
    )
    world_point = matrix[:3, :3] @ local_point + matrix[:3, 3]
    world_normal = np.linalg.inv(matrix[:3, :3]).T @ local_normal
    local = checked_slice(mesh, local_point, local_normal, cap_uv="WORLD", cap_uv_size=0.5, uv_matrix=matrix)
    world = checked_slice(world_mesh, world_point, world_normal, cap_uv="WORLD", cap_uv_size=0.5)
    for (half, caps), (world_half, world_caps) in zip(halves(local), halves(world)):
        np.testing.assert_allclose(cap_uvs(half, caps)[1], cap_uvs(world_half, world_caps)[1], atol=1e-5)


# -- cutting a half again ------------------------------------------------------------


def test_faces_of_an_earlier_cut_keep_material_and_uvs_when_cut_again():
    mesh = uv_sphere(24, 12)
    first = checked_slice(mesh, (0.0, 0.0, 0.1), (0.0, 0.0, 1.0), cap_material_index=1, cap_uv="WORLD")
    half, old_caps = first.upper, first.upper_cap_faces
    old_cap_area = cap_area(half, old_caps)
    old_map = in_plane_map(*cap_uvs(half, old_caps), (0, 0, 1))
    second = checked_slice(half, (0.1, 0.0, 0.5), (1.0, 0.2, 0.1), cap_material_index=2, cap_uv="WORLD")
    old_area = 0.0
    for piece, caps in halves(second):
        material = piece.attributes["material_index"].data
        assert material[caps].tolist() == [2] * len(caps)
        old = np.flatnonzero(material == 1)
        assert len(old) > 0
        old_area += float(face_area(piece)[old].sum())
        # the old cap's pieces stay on the old plane with the old projection
        points, uv = cap_uvs(piece, old)
        np.testing.assert_allclose(points[:, 2], 0.1, atol=1e-12)
        np.testing.assert_allclose(in_plane_map(points, uv, (0, 0, 1)), old_map, atol=1e-5)
        assert set(np.unique(material).tolist()) == {0, 1, 2}
    assert old_area == pytest.approx(old_cap_area, rel=1e-12)


def test_ten_cuts_of_a_sphere_keep_every_fragment_closed_and_the_volume():
    rng = np.random.default_rng(11)
    sphere = uv_sphere(16, 8)
    fragments = [sphere]
    for _ in range(10):
        fragments.sort(key=lambda m: mass_properties(m).volume)
        target = fragments.pop()
        centre = mass_properties(target).center_of_mass
        point = centre + 0.1 * rng.normal(size=3)
        normal = rng.normal(size=3)
        result = checked_slice(target, point, normal, cap_material_index=1)
        assert not result.missed
        fragments += [result.upper, result.lower]
    assert len(fragments) == 11
    total = sum(mass_properties(m).volume for m in fragments)
    assert total == pytest.approx(mass_properties(sphere).volume, rel=1e-9)
    assert sum(signed_volume(m) for m in fragments) == pytest.approx(signed_volume(sphere), rel=1e-9)
    for fragment in fragments:
        assert is_closed_manifold(fragment)


# -- both caps of a cut --------------------------------------------------------------


def cap_polygons(half, caps):
    return [tuple(map(tuple, half.positions[half.faces()[f]].tolist())) for f in caps]


@pytest.mark.parametrize(
    "mesh_factory",
    [
        lambda: shell_in_shell(2.0, 1.0),
        lambda: torus(24, 8),
        lambda: join_meshes(cube(4.0), flip_faces(cube(2.5)), cube(1.0)),
    ],
)
def test_both_caps_are_the_same_faces_turned_opposite_ways(mesh_factory):
    mesh = mesh_factory()
    result = checked_slice(mesh, (0.05, 0.0, 0.0), (0.1, 0.2, 1.0))
    upper = cap_polygons(result.upper, result.upper_cap_faces)
    # reversed from the same first corner, as a flipped face
    lower_flipped = [(p[0],) + p[:0:-1] for p in cap_polygons(result.lower, result.lower_cap_faces)]
    assert sorted(upper) == sorted(lower_flipped)


def test_vertices_snapped_from_just_off_the_plane_still_give_volumes_that_add_up():
    # The normal's tiny z tilts the plane 2.4e-7 away from the box corner (1, -1, -1):
    # within the tolerance, so that corner counts as on the plane and the caps are not
    # quite flat. Both halves still fill them with the same faces.
    mesh = shell_in_shell(2.0, 1.0, "BOX")
    point, normal = (1.0, -1.0, 1.0), (1.0, 0.5, 1.1920929e-07)
    result = checked_slice(mesh, point, normal)
    assert result.cap_loops == 2
    total = mass_properties(result.upper).volume + mass_properties(result.lower).volume
    assert total == pytest.approx(mass_properties(mesh).volume, rel=1e-12)


# -- meshes split at seams cap like their welded copies -------------------------------

SPLIT_MESHES = {
    "cube": cube,
    "uv_sphere": lambda: uv_sphere(16, 8),
    "torus": lambda: torus(16, 6),
    "c_prism": c_prism,
    "shell_in_shell": lambda: shell_in_shell(3.0, 1.0, "SPHERE", 12, 6),
}
SPLIT_PLANES = [
    ((0.05, -0.02, 0.13), (0.3, 0.2, 1.0)),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.1, 0.0, 0.0), (1.0, 0.0, 0.0)),
]


def split_copy(mesh, how):
    """`mesh` split "FACE" (flat shading), at its "UV" seams, or either of those with duplicates that are
    equal only up to float32 rounding ("..._F32")."""
    split = unwelded(mesh, "UVMap" if how.startswith("UV") and "UVMap" in mesh.attributes else "FACE")
    return nudged_duplicates(split) if how.endswith("F32") else split


@pytest.mark.parametrize("how", ["FACE", "UV", "FACE_F32", "UV_F32"])
@pytest.mark.parametrize("name", sorted(SPLIT_MESHES))
def test_a_mesh_split_at_seams_caps_as_its_welded_copy(name, how):
    welded = SPLIT_MESHES[name]()
    split = split_copy(welded, how)
    assert split.num_vertices > welded.num_vertices
    exact = not how.endswith("F32")
    for point, normal in SPLIT_PLANES:
        reference = checked_slice(welded, point, normal)
        result = slice_mesh(split, point, normal)
        assert (result.cap_loops, result.open_chains) == (reference.cap_loops, 0)
        for (half, caps), (welded_half, welded_caps) in zip(halves(result), halves(reference)):
            assert cap_area(half, caps) == pytest.approx(cap_area(welded_half, welded_caps), rel=1e-6)
            assert open_edges_by_position(half, 1e-6) == 0
            half.validate()
            assert edges_match_faces(half)
        total = signed_volume(result.upper) + signed_volume(result.lower)
        assert total == pytest.approx(signed_volume(split), rel=1e-9 if exact else 1e-6)


def test_halves_of_a_mesh_split_at_uv_seams_keep_the_seams():
    split = unwelded(add_test_attributes(uv_sphere(16, 8)), "UVMap")
    result = slice_mesh(split, (0.0, 0.0, 0.1), (0.2, 0.1, 1.0))
    for half, caps in halves(result):
        side = ~np.isin(corner_faces(half.face_offsets), caps)
        uv = half.attributes["UVMap"].data[side]
        vertices = half.corner_verts[side]
        # still split: no vertex of the side faces holds two different UVs, and the seam is still there
        for v in np.unique(vertices).tolist():
            assert len(np.unique(uv[vertices == v], axis=0)) == 1
        assert has_duplicate_vertices(half, 1e-9)
        # cap corners continue the side faces' values at their vertex, as in a welded mesh
        colors = half.attributes["test_corner_color"].data
        expected = affine_test_field("test_corner_color", half.positions[half.corner_verts])
        np.testing.assert_allclose(colors, expected, rtol=1e-6, atol=1e-6)


def test_cap_edges_of_a_split_mesh_are_the_outline_edges_of_the_side_and_of_the_cap():
    split = unwelded(cube(), "FACE")
    result = slice_mesh(split, (0.0, 0.0, 0.3), (0.0, 0.2, 1.0))
    for half, caps, reported in (
        (result.upper, result.upper_cap_faces, result.upper_cap_edges),
        (result.lower, result.lower_cap_faces, result.lower_cap_edges),
    ):
        is_cap_corner = np.isin(corner_faces(half.face_offsets), caps)
        on_plane = np.abs((half.positions[half.edges] - [0, 0, 0.3]) @ (np.array([0, 0.2, 1]) / np.hypot(0.2, 1)))
        along = np.flatnonzero(on_plane.max(axis=1) < 1e-12)
        # a flat-shaded cube cut across four faces: four side edges, and the cap's own four beside them
        assert len(reported) == 8
        np.testing.assert_array_equal(np.sort(reported), along)
        assert len(np.intersect1d(reported, half.corner_edges[is_cap_corner])) == 4


# -- shells of any orientation --------------------------------------------------------


def box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return moved(
        MeshData(cube(1.0).positions * (hi - lo), cube(1.0).corner_verts, cube(1.0).face_offsets), 0.5 * (lo + hi)
    )


def box_volume_above(lo, hi, z):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return float(np.prod(hi[:2] - lo[:2]) * np.clip(hi[2] - max(z, lo[2]), 0, None))


BOXES = {
    # (lo, hi, outward) per shell
    "overlapping": [((-1, -1, -1), (1, 1, 1), True), ((0, -0.5, -0.5), (2, 1.5, 1.5), True)],
    "nested": [((-2, -2, -2), (2, 2, 2), True), ((-1, -1, -1), (1, 1, 1), True)],
    "coincident": [((-1, -1, -1), (1, 1, 1), True), ((-1, -1, -1), (1, 1, 1), True)],
    "coincident_hollow": [((-2, -2, -2), (2, 2, 2), True), ((-1, -1, -1), (1, 1, 1), False)] * 2,
    "nested_holes": [
        ((-3, -3, -3), (3, 3, 3), True),
        ((-2, -2, -2), (2, 2, 2), False),
        ((-1, -1, -1), (1, 1, 1), False),
    ],
    "three_overlapping": [
        ((-1, -1, -1), (1, 1, 1), True),
        ((0, 0, -1.5), (2, 2, 0.5), True),
        ((-0.5, 0.5, -0.8), (0.5, 2.5, 1.2), True),
    ],
}


@pytest.mark.parametrize("inside_out", [False, True])
@pytest.mark.parametrize("name", sorted(BOXES))
def test_shells_of_one_orientation_in_one_mesh_give_closed_halves_of_the_right_volume(name, inside_out):
    shells = BOXES[name]
    mesh = join_meshes(
        *[box(lo, hi) if outward != inside_out else flip_faces(box(lo, hi)) for lo, hi, outward in shells]
    )
    z = 0.3
    for normal in ((0.0, 0.0, 1.0), (0.0, 0.02, 1.0)):
        result = slice_mesh(mesh, (0.0, 0.0, z), normal)
        assert result.open_chains == 0
        for half, _ in halves(result):
            half.validate()
            assert edges_match_faces(half) and is_closed_manifold(half)
        total = signed_volume(result.upper) + signed_volume(result.lower)
        assert total == pytest.approx(signed_volume(mesh), rel=1e-9)
        if normal[1] == 0:
            # every shell counts with its own orientation, overlaps as often as they overlap
            expected = sum(
                (1 if outward != inside_out else -1) * box_volume_above(lo, hi, z) for lo, hi, outward in shells
            )
            assert signed_volume(result.upper) == pytest.approx(expected, rel=1e-12)


def test_two_overlapping_boxes_keep_both_caps_where_they_overlap():
    shells = BOXES["overlapping"]
    mesh = join_meshes(*[box(lo, hi) for lo, hi, _ in shells])
    result = slice_mesh(mesh, (0.0, 0.0, 0.3), (0.0, 0.0, 1.0))
    assert result.cap_loops == 2
    for sign, (half, caps) in zip((1, -1), halves(result)):
        # each box's section, facing out of the half
        assert cap_area(half, caps) == pytest.approx(4.0 + 4.0, rel=1e-12)
        vectors = face_normals_area_weighted(half)[caps]
        np.testing.assert_allclose(vectors[:, 2], -sign * np.linalg.norm(vectors, axis=1), rtol=1e-12)


def test_coincident_shells_cap_and_shatter_without_error():
    from blade_slice.core.fracture.planes import shatter_mesh

    mesh = join_meshes(cube(), cube())
    result = slice_mesh(mesh, (0.1, 0.0, 0.2), (0.3, 0.1, 1.0))
    assert result.cap_loops == 2
    for half, caps in halves(result):
        assert is_closed_manifold(half) and len(caps) == 2
        assert cap_area(half, caps[:1]) == pytest.approx(cap_area(half, caps[1:]), rel=1e-12)
    pieces = shatter_mesh(mesh, 6, seed=3).pieces
    assert len(pieces) == 6
    for piece in pieces:
        assert is_closed_manifold(piece.mesh)
    assert sum(signed_volume(p.mesh) for p in pieces) == pytest.approx(signed_volume(mesh), rel=1e-9)


def test_self_touching_shells_cap_closed():
    # Two cubes sharing one edge, welded there (a non-manifold edge, as in scanned meshes), and
    # two sharing one vertex: each section has two loops touching at a point.
    edge_pair = MeshData.from_pydata(
        np.concatenate([cube().positions, cube().positions + [2.0, 2.0, 0.0]]),
        cube().faces() + [[v + 8 for v in f] for f in cube().faces()],
    )
    shared = {tuple(p): i for i, p in enumerate(edge_pair.positions.tolist()[:8])}
    remap = [shared.get(tuple(p), i) for i, p in enumerate(edge_pair.positions.tolist())]
    edge_pair = MeshData.from_pydata(edge_pair.positions, [[remap[v] for v in f] for f in edge_pair.faces()])
    corner_pair = join_meshes(cube(), moved(cube(), [2.0, 2.0, 2.0]))
    for mesh, point, normal in (
        (edge_pair, (0.0, 0.0, 0.2), (0.0, 0.0, 1.0)),
        (edge_pair, (1.0, 1.0, 0.0), (0.3, -0.2, 1.0)),
        (corner_pair, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0)),
    ):
        result = slice_mesh(mesh, point, normal)
        for half, _ in halves(result):
            assert open_edges_by_position(half) == 0
        assert signed_volume(result.upper) + signed_volume(result.lower) == pytest.approx(signed_volume(mesh), rel=1e-9)


@st.composite
def compound_cuts(draw):
    """Two or three shells in one mesh (overlapping, nested, coincident, some inside out) and a plane."""
    shells = []
    for _ in range(draw(st.integers(2, 3))):
        if shells and draw(st.integers(0, 4)) == 0:
            shells.append(shells[-1])  # a coincident copy
            continue
        kind = draw(st.sampled_from(["cube", "sphere", "torus"]))
        if kind == "cube":
            shell = cube(2.0)
        elif kind == "sphere":
            shell = uv_sphere(draw(st.integers(5, 10)), draw(st.integers(3, 6)))
        else:
            shell = torus(draw(st.integers(6, 12)), draw(st.integers(3, 6)), 1.0, draw(st.floats(0.2, 0.6)))
        scale = draw(st.floats(0.3, 1.5))
        offset = np.array(draw(st.lists(st.floats(-0.8, 0.8), min_size=3, max_size=3)))
        shell = MeshData(shell.positions * scale + offset, shell.corner_verts, shell.face_offsets)
        shells.append(flip_faces(shell) if draw(st.integers(0, 3)) == 0 else shell)
    mesh = join_meshes(*shells)
    point = np.array(draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3)))
    normal = np.array(draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3)))
    if np.linalg.norm(normal) < 0.1:
        normal = np.array([0.0, 0.0, 1.0])
    return mesh, [abs(signed_volume(s)) for s in shells], point, normal


@given(compound_cuts())
def test_random_cuts_of_shells_in_one_mesh_close_both_halves_and_keep_the_volume(case):
    mesh, shell_volumes, point, normal = case
    result = slice_mesh(mesh, point, normal)
    assert result.open_chains == 0
    distinct = not has_duplicate_vertices(mesh, 1e-9)
    for half, _ in halves(result):
        half.validate()
        assert edges_match_faces(half)
        assert open_edges_by_position(half, 1e-9) == 0
        if distinct:
            assert is_closed_manifold(half)
    total = signed_volume(result.upper) + signed_volume(result.lower)
    assert abs(total - signed_volume(mesh)) <= 1e-9 * sum(shell_volumes)


@pytest.mark.parametrize("seed", [0, 3, 7])
def test_shattering_split_overlapping_and_coincident_shells_leaves_no_piece_open(seed):
    from blade_slice.core.fracture.planes import shatter_mesh

    sphere = unwelded(uv_sphere(12, 6), "UVMap")
    del sphere.attributes["UVMap"]
    mesh = join_meshes(sphere, moved(unwelded(cube(), "FACE"), [0.6, 0.2, 0.0]), cube(1.2), cube(1.2))
    pieces = shatter_mesh(mesh, 16, seed=seed).pieces
    assert len(pieces) == 16
    size = float(np.ptp(mesh.positions, axis=0).max())
    for piece in pieces:
        assert open_edges_by_position(piece.mesh, 1e-9 * size) == 0
    total = sum(signed_volume(p.mesh) for p in pieces)
    assert total == pytest.approx(signed_volume(mesh), rel=1e-9)


def test_open_outlines_are_counted_per_half():
    closed = cylinder(16)
    sides = np.flatnonzero(closed.face_sizes == 4)
    tube = MeshData.from_pydata(closed.positions, [closed.faces()[f] for f in sides.tolist()])
    # lengthwise, each half's outline is two lines down the tube's wall: two open outlines, no cap
    along = slice_mesh(tube, (0.1, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert (along.upper_open_chains, along.lower_open_chains, along.open_chains) == (2, 2, 2)
    assert len(along.upper_cap_faces) == len(along.lower_cap_faces) == 0
    # across, the outline is a closed ring: capped, nothing open
    across = slice_mesh(tube, (0.0, 0.0, 0.3), (0.0, 0.0, 1.0))
    assert (across.upper_open_chains, across.lower_open_chains, across.cap_loops) == (0, 0, 1)
    # one half can have more: the plane along the rim of the tube's open end bounds only the lower half
    rim = slice_mesh(tube, (0.0, 0.0, 0.99), (0.0, 0.0, 1.0))
    assert (rim.upper_open_chains, rim.lower_open_chains) == (0, 0)
    for half, _ in halves(rim):
        assert open_edges_by_position(half) == boundary_edge_count(half)


def test_a_solid_whose_faces_cross_themselves_cuts_into_closed_halves():
    """A pentagram prism: its end faces wind twice round the centre, as the cap of a self-intersecting
    surface does (a cow's, re-cut in a shatter). Each side of such a face gets nested chords, so the
    halves close and the signed volumes, which count the centre twice, add up."""
    angles = np.pi / 2 + np.arange(5) * 4 * np.pi / 5
    mesh = prism(np.stack([np.cos(angles), np.sin(angles)], axis=1))
    assert is_closed_manifold(mesh)
    rng = np.random.default_rng(1)
    cut = 0
    for _ in range(200):
        result = slice_mesh(mesh, rng.uniform(-0.8, 0.8, 3), rng.normal(size=3))
        if result.missed:
            continue
        cut += 1
        assert is_closed_manifold(result.upper) and is_closed_manifold(result.lower)
        assert signed_volume(result.upper) + signed_volume(result.lower) == pytest.approx(signed_volume(mesh), rel=1e-9)
    assert cut > 100
