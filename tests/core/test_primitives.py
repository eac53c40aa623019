import numpy as np
import pytest
from mesh_checks import (
    boundary_edge_count,
    edges_match_faces,
    euler_characteristic,
    face_area,
    face_normals_area_weighted,
    has_duplicate_vertices,
    is_closed_manifold,
    non_manifold_edge_count,
    signed_volume,
    total_area,
)

from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.ragged import corner_faces
from tests.support.meshes import AFFINE_TEST_FIELDS, add_test_attributes, affine_test_field, shell_in_shell
from tests.support.primitives import (
    c_prism,
    cube,
    cylinder,
    flip_faces,
    join_meshes,
    open_grid,
    prism,
    torus,
    uv_sphere,
)

# (name, factory, Euler characteristic)
CLOSED = [
    ("cube", lambda: cube(), 2),
    ("cube_small", lambda: cube(0.1), 2),
    ("uv_sphere", lambda: uv_sphere(), 2),
    ("uv_sphere_coarse", lambda: uv_sphere(3, 3), 2),
    ("uv_sphere_triangulated", lambda: uv_sphere(12, 7, 0.5, triangulate=True), 2),
    ("torus", lambda: torus(), 0),
    ("torus_coarse", lambda: torus(3, 3, 2.0, 1.0), 0),
    ("c_prism", lambda: c_prism(), 2),
    ("cylinder", lambda: cylinder(), 2),
    ("cylinder_triangle", lambda: cylinder(3), 2),
    ("shell_box", lambda: shell_in_shell(), 4),
    ("shell_sphere", lambda: shell_in_shell(3.0, 1.0, "SPHERE", 16, 8), 4),
]


def face_centroids(mesh):
    p = mesh.positions[mesh.corner_verts]
    faces = corner_faces(mesh.face_offsets)
    sums = np.stack([np.bincount(faces, p[:, k], mesh.num_faces) for k in range(3)], axis=1)
    return sums / mesh.face_sizes[:, None]


@pytest.mark.parametrize("name, factory, euler", CLOSED, ids=[c[0] for c in CLOSED])
def test_closed_primitives_are_valid_welded_outward_manifolds(name, factory, euler):
    mesh = factory()
    mesh.validate()
    assert mesh.positions.dtype == np.float64
    assert is_closed_manifold(mesh)
    assert boundary_edge_count(mesh) == 0
    assert edges_match_faces(mesh)
    assert not has_duplicate_vertices(mesh, 1e-6)
    assert euler_characteristic(mesh) == euler
    assert signed_volume(mesh) > 0


@pytest.mark.parametrize("segments, rings", [(3, 3), (8, 4), (32, 16), (7, 5)])
@pytest.mark.parametrize("triangulate", [False, True])
def test_uv_sphere_counts_and_radius(segments, rings, triangulate):
    mesh = uv_sphere(segments, rings, 2.5, triangulate)
    quads = segments * (rings - 2)
    assert mesh.num_vertices == segments * (rings - 1) + 2
    sizes = mesh.face_sizes
    if triangulate:
        assert mesh.num_faces == 2 * segments * (rings - 1)
        assert np.all(sizes == 3)
    else:
        assert mesh.num_faces == segments * rings
        assert np.count_nonzero(sizes == 4) == quads
        assert np.count_nonzero(sizes == 3) == 2 * segments
    np.testing.assert_allclose(np.linalg.norm(mesh.positions, axis=1), 2.5)
    # Each face's normal points away from the centre.
    normals = face_normals_area_weighted(mesh)
    assert np.all(np.einsum("ij,ij->i", normals, face_centroids(mesh)) > 0)


def test_benchmark_sphere_size():
    mesh = uv_sphere(512, 256, triangulate=True)
    assert mesh.num_faces == 261_120
    assert np.all(mesh.face_sizes == 3)
    assert is_closed_manifold(mesh)


@pytest.mark.parametrize("triangulate", [False, True])
def test_uv_sphere_uv_map_has_one_meridian_seam(triangulate):
    segments, rings = 12, 6
    mesh = uv_sphere(segments, rings, triangulate=triangulate)
    uv_attr = mesh.attributes["UVMap"]
    assert (uv_attr.domain, uv_attr.data_type) == ("CORNER", "FLOAT2")
    assert uv_attr.is_uv_map
    uv = uv_attr.data.astype(np.float64)
    assert uv.min() >= 0 and uv.max() <= 1
    p = mesh.positions[mesh.corner_verts]

    # v follows latitude everywhere.
    np.testing.assert_allclose(uv[:, 1], 1 - np.arccos(np.clip(p[:, 2], -1, 1)) / np.pi, atol=1e-6)

    # u follows longitude, except that seam corners read 0 or 1.
    off_pole = np.abs(p[:, 2]) < 1 - 1e-9
    longitude = np.mod(np.arctan2(p[:, 1], p[:, 0]) / (2 * np.pi), 1.0)
    on_seam = off_pole & (np.abs(p[:, 1]) < 1e-12) & (p[:, 0] > 0)
    rest = off_pole & ~on_seam
    np.testing.assert_allclose(uv[rest, 0], longitude[rest], atol=1e-6)
    assert set(np.round(uv[on_seam, 0], 6)) == {0.0, 1.0}
    # Each seam vertex has corners on both sides.
    for vertex in np.unique(mesh.corner_verts[on_seam]):
        values = uv[mesh.corner_verts == vertex, 0]
        assert values.min() == 0 and values.max() == 1

    # Continuous per face: a face's u spans one segment at most.
    starts = mesh.face_offsets[:-1]
    u_span = np.maximum.reduceat(uv[:, 0], starts) - np.minimum.reduceat(uv[:, 0], starts)
    assert u_span.max() <= 1 / segments + 1e-6


def test_torus_counts_shape_and_uvs():
    major, minor, big, small = 24, 8, 2.0, 0.5
    mesh = torus(major, minor, big, small)
    assert mesh.num_vertices == major * minor
    assert mesh.num_faces == major * minor
    assert np.all(mesh.face_sizes == 4)
    ring_distance = np.hypot(mesh.positions[:, 0], mesh.positions[:, 1]) - big
    np.testing.assert_allclose(np.hypot(ring_distance, mesh.positions[:, 2]), small)

    uv = mesh.attributes["UVMap"].data.astype(np.float64)
    assert uv.min() == 0 and uv.max() == 1
    starts = mesh.face_offsets[:-1]
    for k, steps in ((0, major), (1, minor)):
        span = np.maximum.reduceat(uv[:, k], starts) - np.minimum.reduceat(uv[:, k], starts)
        np.testing.assert_allclose(span, 1 / steps, rtol=1e-6)
    # u follows the angle around Z away from its seam.
    p = mesh.positions[mesh.corner_verts]
    angle = np.mod(np.arctan2(p[:, 1], p[:, 0]) / (2 * np.pi), 1.0)
    off_seam = uv[:, 0] < 1 - 1e-6
    np.testing.assert_allclose(uv[off_seam, 0], angle[off_seam], atol=1e-6)


def test_c_prism_has_single_concave_octagon_caps():
    width, height, depth, thickness, gap = 3.0, 2.0, 0.5, 0.75, 1.25
    mesh = c_prism(width, height, depth, thickness, gap)
    caps = np.flatnonzero(mesh.face_sizes == 8)
    assert len(caps) == 2
    assert mesh.num_faces == 10
    section = width * height - (width - thickness) * gap
    np.testing.assert_allclose(face_area(mesh)[caps], section)
    # Concave: turning directions along each cap disagree.
    for face in caps:
        ring = mesh.positions[mesh.faces()[face]]
        turns = np.cross(np.roll(ring, -1, axis=0) - ring, np.roll(ring, -2, axis=0) - np.roll(ring, -1, axis=0))
        normal = face_normals_area_weighted(mesh)[face]
        signs = np.sign(turns @ normal)
        assert signs.min() < 0 < signs.max()
    np.testing.assert_allclose(signed_volume(mesh), section * depth)


def test_cylinder_has_ngon_caps_and_polygon_volume():
    n, radius, depth = 10, 1.5, 3.0
    mesh = cylinder(n, radius, depth)
    assert sorted(mesh.face_sizes.tolist()) == [4] * n + [n, n]
    polygon_area = 0.5 * n * radius**2 * np.sin(2 * np.pi / n)
    np.testing.assert_allclose(signed_volume(mesh), polygon_area * depth)
    np.testing.assert_allclose(mesh.positions[:, 2].min(), -depth / 2)
    np.testing.assert_allclose(mesh.positions[:, 2].max(), depth / 2)


def test_prism_reverses_a_clockwise_profile():
    profile = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [0.5, 0.5], [0.0, 2.0]])
    ccw = prism(profile, 1.0)
    cw = prism(profile[::-1], 1.0)
    assert is_closed_manifold(cw)
    np.testing.assert_allclose(signed_volume(cw), signed_volume(ccw))
    np.testing.assert_allclose(signed_volume(ccw), 1.25)


def test_cube_geometry():
    mesh = cube(3.0)
    assert (mesh.num_vertices, mesh.num_edges, mesh.num_faces) == (8, 12, 6)
    assert np.all(mesh.face_sizes == 4)
    np.testing.assert_allclose(np.abs(mesh.positions), 1.5)
    np.testing.assert_allclose(signed_volume(mesh), 27.0)
    np.testing.assert_allclose(total_area(mesh), 54.0)


def test_open_grid_is_open_flat_and_faces_up():
    nx, ny, size = 5, 3, 4.0
    mesh = open_grid(nx, ny, size)
    mesh.validate()
    assert mesh.num_vertices == (nx + 1) * (ny + 1)
    assert mesh.num_faces == nx * ny
    assert not is_closed_manifold(mesh)
    assert boundary_edge_count(mesh) == 2 * (nx + ny)
    assert non_manifold_edge_count(mesh) == 0
    assert euler_characteristic(mesh) == 1
    assert not has_duplicate_vertices(mesh, 1e-6)
    normals = face_normals_area_weighted(mesh)
    assert np.all(normals[:, 2] > 0)
    np.testing.assert_allclose(normals[:, :2], 0)
    np.testing.assert_allclose(total_area(mesh), size * size)
    np.testing.assert_allclose(np.abs(mesh.positions[:, :2]).max(axis=0), size / 2)


@pytest.mark.parametrize("shape, expected", [("BOX", 27.0 - 1.0), ("SPHERE", None)])
def test_shell_in_shell_is_hollow(shape, expected):
    mesh = shell_in_shell(3.0, 1.0, shape, 24, 12)
    outer_faces = (cube(3.0) if shape == "BOX" else uv_sphere(24, 12, 1.5)).num_faces
    inner_faces = (cube(1.0) if shape == "BOX" else uv_sphere(24, 12, 0.5)).num_faces
    assert mesh.num_faces == outer_faces + inner_faces
    outer_volume = signed_volume(cube(3.0) if shape == "BOX" else uv_sphere(24, 12, 1.5))
    inner_volume = signed_volume(cube(1.0) if shape == "BOX" else uv_sphere(24, 12, 0.5))
    np.testing.assert_allclose(signed_volume(mesh), outer_volume - inner_volume)
    if expected is not None:
        np.testing.assert_allclose(signed_volume(mesh), expected)
    # Outer faces point away from the centre, inner ones towards it.
    facing = np.einsum("ij,ij->i", face_normals_area_weighted(mesh), face_centroids(mesh))
    assert np.all(facing[:outer_faces] > 0)
    assert np.all(facing[outer_faces:] < 0)


def test_flip_faces_reverses_winding_and_carries_corner_attributes():
    mesh = uv_sphere(8, 4)
    flipped = flip_faces(mesh)
    assert is_closed_manifold(flipped)
    np.testing.assert_allclose(signed_volume(flipped), -signed_volume(mesh))
    starts = mesh.face_offsets[:-1]
    assert np.array_equal(flipped.corner_verts[starts], mesh.corner_verts[starts])
    for original, reversed_face in zip(mesh.faces(), flipped.faces()):
        assert reversed_face == [original[0]] + original[:0:-1]

    # Each (vertex, uv) pair survives, now on the flipped face's corner.
    def pairs(m):
        uv = m.attributes["UVMap"].data
        faces = corner_faces(m.face_offsets)
        return sorted(zip(faces.tolist(), m.corner_verts.tolist(), map(tuple, uv.tolist())))

    assert pairs(flipped) == pairs(mesh)
    assert np.array_equal(flipped.edges, mesh.edges)


def test_join_meshes_keeps_islands_and_attributes():
    a, b = uv_sphere(6, 4), torus(6, 4)
    joined = join_meshes(a, b)
    joined.validate()
    assert edges_match_faces(joined)
    assert joined.num_vertices == a.num_vertices + b.num_vertices
    assert joined.num_edges == a.num_edges + b.num_edges
    assert joined.num_faces == a.num_faces + b.num_faces
    assert euler_characteristic(joined) == 2
    np.testing.assert_array_equal(
        joined.attributes["UVMap"].data, np.concatenate([a.attributes["UVMap"].data, b.attributes["UVMap"].data])
    )
    with pytest.raises(ValueError, match="different attributes"):
        join_meshes(a, cube())
    with pytest.raises(ValueError):
        join_meshes()


def test_add_test_attributes_covers_every_kind():
    mesh = add_test_attributes(torus(8, 4), np.random.default_rng(1))
    mesh.validate()
    kinds = {(a.domain, a.data_type) for a in mesh.attributes.values()}
    for kind in [
        ("POINT", "FLOAT"),
        ("POINT", "FLOAT_VECTOR"),
        ("CORNER", "FLOAT_COLOR"),
        ("FACE", "INT"),
        ("EDGE", "FLOAT"),
        ("POINT", "BOOLEAN"),
    ]:
        assert kind in kinds
    for name, (domain, _, _, _) in AFFINE_TEST_FIELDS.items():
        points = mesh.positions if domain == "POINT" else mesh.positions[mesh.corner_verts]
        np.testing.assert_allclose(mesh.attributes[name].data, affine_test_field(name, points), rtol=1e-6, atol=1e-6)
    bools = mesh.attributes["test_point_bool"].data
    assert bools.dtype == bool and 0 < bools.sum() < len(bools)
    assert len(np.unique(mesh.attributes["test_face_int"].data)) > 1
    with pytest.raises(ValueError, match="affine test fields"):
        affine_test_field("nope", mesh.positions)


@pytest.mark.parametrize(
    "make",
    [
        lambda: cube(0),
        lambda: cube(-1),
        lambda: uv_sphere(2, 8),
        lambda: uv_sphere(8, 2),
        lambda: uv_sphere(8, 4, radius=float("nan")),
        lambda: uv_sphere(8.5, 4),
        lambda: torus(minor_radius=1.0, major_radius=1.0),
        lambda: c_prism(thickness=2.0, width=2.0),
        lambda: c_prism(gap=3.0, height=2.0),
        lambda: cylinder(2),
        lambda: open_grid(0, 3),
        lambda: shell_in_shell(1.0, 1.0),
        lambda: shell_in_shell(shape="CONE"),
        lambda: prism(np.array([[0, 0], [1, 1], [2, 2]])),
        lambda: prism(np.zeros((2, 2))),
    ],
)
def test_bad_arguments_raise_value_error(make):
    with pytest.raises(ValueError):
        make()


# -- the checks themselves must catch defects --------------------------------


def test_checks_catch_holes_flips_and_duplicates():
    mesh = cube()
    faces = mesh.faces()
    holed = MeshData.from_pydata(mesh.positions, faces[1:])
    assert not is_closed_manifold(holed)
    assert boundary_edge_count(holed) == 4

    one_flipped = MeshData.from_pydata(mesh.positions, [faces[0][::-1]] + faces[1:])
    assert not is_closed_manifold(one_flipped)
    assert boundary_edge_count(one_flipped) == 0

    doubled = MeshData.from_pydata(mesh.positions, faces + [faces[0]])
    assert not is_closed_manifold(doubled)
    assert non_manifold_edge_count(doubled) == 4

    # A cube with separate vertices per face: duplicates, and no shared edges.
    unwelded = MeshData.from_pydata(mesh.positions[np.concatenate(faces)], np.arange(24).reshape(6, 4))
    assert has_duplicate_vertices(unwelded, 1e-9)
    assert boundary_edge_count(unwelded) == 24

    near = MeshData.from_pydata([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1e-4, 1e-4, 0]], [[0, 1, 2]])
    assert has_duplicate_vertices(near, 2e-4)
    assert not has_duplicate_vertices(near, 1e-4)

    broken_edges = cube()
    broken_edges.corner_edges = np.roll(broken_edges.corner_edges, 1)
    assert not edges_match_faces(broken_edges)
    assert is_closed_manifold(MeshData.empty())
