"""Caps: concave sections, holes, shells in shells, orientation, material, boundary edges,
UVs and their frame, and re-cutting capped halves."""

import numpy as np
import pytest

from blade_slice.core.mass import mass_properties
from blade_slice.core.mesh_data import MeshData, corner_faces
from blade_slice.core.primitives import (
    c_prism, cube, flip_faces, join_meshes, shell_in_shell, torus, uv_sphere,
)
from blade_slice.core.slicer import slice_mesh
from mesh_checks import (
    boundary_edge_count, checked_slice, face_area, face_normals_area_weighted, halves, is_closed_manifold,
    signed_volume, slice_problems,
)


def cap_area(half, caps):
    return float(face_area(half)[caps].sum())


def regular_polygon_area(sides, radius):
    return 0.5 * sides * radius**2 * np.sin(2 * np.pi / sides)


def moved(mesh, offset):
    return MeshData(mesh.positions + offset, mesh.corner_verts, mesh.face_offsets, mesh.edges, mesh.corner_edges,
                    dict(mesh.attributes))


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
    mesh = join_meshes(with_uv_map(cube(4.0)), moved(hole, [-1, 0, 0]), moved(hole, [1, 0, 0]), moved(hole, [0, 1.1, 0]),
                       moved(hole, [0, -1.1, 0]))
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
        np.testing.assert_allclose(vectors / np.linalg.norm(vectors, axis=1, keepdims=True),
                                   np.broadcast_to(-sign * unit, vectors.shape), atol=1e-12)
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


@pytest.mark.parametrize("mesh_factory, loops", [(cube, 1), (lambda: shell_in_shell(3.0, 1.0), 2),
                                                (lambda: torus(24, 8), 2)])
def test_cap_edges_are_the_edges_between_cap_and_side_faces(mesh_factory, loops):
    mesh = mesh_factory()
    result = checked_slice(mesh, (0.0, 0.0, 0.05), (0.05, 0.0, 1.0))
    assert result.cap_loops == loops
    for half, caps, reported in ((result.upper, result.upper_cap_faces, result.upper_cap_edges),
                                 (result.lower, result.lower_cap_faces, result.lower_cap_edges)):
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
    for open_half, closed_half, caps in ((result.upper, capped.upper, capped.upper_cap_faces),
                                         (result.lower, capped.lower, capped.lower_cap_faces)):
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


def test_bounds_cap_uvs_fill_zero_to_one_in_every_uv_map():
    mesh = uv_sphere(16, 8)
    mesh.add_attribute("second", "CORNER", np.full((mesh.num_corners, 2), 0.5, np.float32), "FLOAT2")
    result = checked_slice(mesh, (0.0, 0.2, 0.1), (0.3, 1.0, 0.2), cap_uv="BOUNDS")
    for half, caps in halves(result):
        for name in ("UVMap", "second"):
            _, uv = cap_uvs(half, caps, name)
            np.testing.assert_allclose(uv.min(axis=0), [0, 0], atol=1e-7)
            np.testing.assert_allclose(uv.max(axis=0), [1, 1], atol=1e-7)
        # side faces keep their own UVs
        side = ~np.isin(corner_faces(half.face_offsets), caps)
        assert np.all(half.attributes["second"].data[side] == 0.5)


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
    for mesh, point in ((with_uv_map(cube()), (0.0, 0.0, 0.3)), (uv_sphere(16, 8, 0.7), (0.1, 0.2, -0.2)),
                        (moved(torus(24, 8), [5, -3, 2]), (5.0, -3.0, 2.05))):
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
    world_mesh = MeshData(mesh.positions @ matrix[:3, :3].T + matrix[:3, 3], mesh.corner_verts, mesh.face_offsets,
                          mesh.edges, mesh.corner_edges, dict(mesh.attributes))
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


@pytest.mark.parametrize("mesh_factory", [lambda: shell_in_shell(2.0, 1.0), lambda: torus(24, 8),
                                          lambda: join_meshes(cube(4.0), flip_faces(cube(2.5)), cube(1.0))])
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
