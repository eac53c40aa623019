"""Non-planar faces, rims in the plane and flat sheets (issue 23).

A non-planar face is measured by the fan of triangles from its first corner (mass.py, as Blender does); the
slicer fans the faces a straight chord would split off that fan, so halves of a closed mesh are closed and
their volumes by that rule add up. An open border lying in the plane is a rim, not a section: it gets no cap.
A cut that misses or only touches returns the mesh as it was.
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mesh_checks import boundary_edge_count, edges_match_faces, face_area, is_closed_manifold, total_area

from blade_slice.core.mesh.mass import volume_and_center
from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.primitives import cube, cylinder, join_meshes, open_grid, uv_sphere


def twisted_box(h: float) -> MeshData:
    """A unit box whose top quad is twisted: its corners alternate h above and below z = 1."""
    positions = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1 + h), (1, 0, 1 - h), (1, 1, 1 + h), (0, 1, 1 - h)]
    faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    return MeshData.from_pydata(positions, faces)


def volume(mesh: MeshData) -> float:
    return volume_and_center(mesh)[0]


def assert_closed_halves(mesh: MeshData, result, slack: float = 0.0) -> None:
    """Both halves valid, closed and consistently oriented, their volumes by the fan rule adding up to 1e-9
    relative (plus `slack`)."""
    for half in (result.upper, result.lower):
        half.validate()
        assert edges_match_faces(half)
        assert is_closed_manifold(half)
    assert result.open_chains == 0
    total = volume(result.upper) + volume(result.lower)
    assert total == pytest.approx(volume(mesh), rel=1e-9, abs=slack)


def source_faces(mesh: MeshData) -> MeshData:
    mesh.add_attribute("source_face", "FACE", np.arange(mesh.num_faces, dtype=np.int32), "INT")
    return mesh


# -- non-planar faces ----------------------------------------------------------------------


@pytest.mark.parametrize("h", [0.05, 0.1, 0.3])
def test_the_twisted_box_cut_through_its_twisted_quad_gives_closed_halves(h):
    mesh = twisted_box(h)
    result = slice_mesh(mesh, (0.5, 0.5, 1.0), (0, 0, 1))  # all four corners alternate sides
    assert result.crossings == 6  # the top's four edges and the two side edges up to its raised corners
    assert_closed_halves(mesh, result)


@pytest.mark.parametrize("h", [0.05, 0.1, 0.3])
def test_the_twisted_box_cut_by_1000_random_planes_gives_closed_halves_whose_volumes_add_up(h):
    mesh = twisted_box(h)
    rng = np.random.default_rng(23)
    cut = 0
    for _ in range(1000):
        point = rng.uniform([0, 0, -h], [1, 1, 1 + h])
        result = slice_mesh(mesh, point, rng.normal(size=3))
        if result.missed:
            continue
        cut += 1
        assert_closed_halves(mesh, result)
    assert cut > 900


def top_pieces(mesh: MeshData, result) -> list[int]:
    """Corner counts of the pieces of the twisted box's top (face 1) in both halves."""
    sizes = []
    for half in (result.upper, result.lower):
        from_top = half.attributes["source_face"].data == 1
        sizes += half.face_sizes[from_top].tolist()
    return sorted(sizes)


def test_a_twisted_quad_cut_along_its_fan_stays_one_piece_a_side():
    mesh = source_faces(twisted_box(0.3))
    # Corner 5, alone beyond the plane: both crossings lie on the fan triangle (4, 5, 6).
    result = slice_mesh(mesh, (0.8, 0.2, 0.0), (1, -1, 0))
    assert_closed_halves(mesh, result)
    assert top_pieces(mesh, result) == [3, 5]


def test_a_twisted_quad_cut_across_its_fan_is_cut_as_its_fan():
    mesh = source_faces(twisted_box(0.3))
    result = slice_mesh(mesh, (0.5, 0.5, 0.5), (1, 0, 0))  # across the diagonal 4-6
    assert_closed_halves(mesh, result)
    assert top_pieces(mesh, result) == [3, 3, 4, 4]  # each fan triangle cut in two


@pytest.mark.parametrize("normal", [(1, 0, 0), (1, 1, 0), (1, 0.3, 0.2)])
def test_planar_quads_crossed_twice_stay_one_piece_a_side(normal):
    mesh = source_faces(twisted_box(0.0))
    result = slice_mesh(mesh, (0.5, 0.4, 0.5), normal)
    assert_closed_halves(mesh, result)
    assert len(top_pieces(mesh, result)) == 2


def cube_sphere(n: int) -> MeshData:
    """A cube of n x n quads a side, its vertices pushed onto the unit sphere, with a per-face-grid UV map."""
    # (normal, u, v) with u x v = normal: quads wound counter-clockwise from outside.
    frames = [
        ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
        ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
        ((0, 1, 0), (0, 0, 1), (1, 0, 0)),
        ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
        ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
        ((0, 0, -1), (0, 1, 0), (1, 0, 0)),
    ]
    grid = np.arange(n + 1)
    i, j = np.meshgrid(grid, grid, indexing="ij")
    points, quads, uvs = [], [], []
    for k, (normal, u, v) in enumerate(frames):
        p = np.asarray(normal) * n + np.multiply.outer(2 * i - n, u) + np.multiply.outer(2 * j - n, v)
        points.append(p.reshape(-1, 3))
        a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        base = k * (n + 1) ** 2 + a * (n + 1) + b
        quads.append(np.stack([base, base + n + 1, base + n + 2, base + 1], axis=-1).reshape(-1, 4))
        corner_ij = np.stack([a, a + 1, a + 1, a], axis=-1), np.stack([b, b, b + 1, b + 1], axis=-1)
        uvs.append(np.stack([(k + corner_ij[0] / n) / 6, corner_ij[1] / n], axis=-1).reshape(-1, 2))
    grid_points = np.concatenate(points)
    unique, welded = np.unique(grid_points, axis=0, return_inverse=True)
    positions = unique / np.linalg.norm(unique, axis=1, keepdims=True)
    mesh = MeshData.from_pydata(positions, welded.reshape(-1)[np.concatenate(quads)])
    mesh.add_attribute("UVMap", "CORNER", np.concatenate(uvs).reshape(-1, 2).astype(np.float32), "FLOAT2")
    return source_faces(mesh)


@given(
    st.integers(2, 6),
    st.floats(0.0, 0.3),
    st.integers(0, 2**32 - 1),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1),
    st.lists(st.floats(-0.9, 0.9), min_size=3, max_size=3),
)
def test_jittered_cube_spheres_cut_into_closed_halves_whose_volumes_add_up(n, jitter, seed, normal, point):
    mesh = cube_sphere(n)
    rng = np.random.default_rng(seed)
    mesh.positions = mesh.positions + rng.uniform(-jitter, jitter, mesh.positions.shape) / n  # non-planar quads
    unit = np.asarray(normal) / np.linalg.norm(normal)
    distance = mesh.positions @ unit - np.asarray(point) @ unit
    snap = 1e-6 * np.ptp(distance)
    corner_side = np.sign(np.where(np.abs(distance) <= snap, 0, distance))[mesh.corner_verts]
    starts = mesh.face_offsets[:-1]
    crossed = (np.maximum.reduceat(corner_side, starts) > 0) & (np.minimum.reduceat(corner_side, starts) < 0)
    result = slice_mesh(mesh, point, normal)
    # A quad within the snap distance of planar is split as planar (docs/caps.md): its pieces' volumes
    # differ from its fan's by at most about that distance times its area.
    assert_closed_halves(mesh, result, slack=snap * face_area(mesh)[crossed].sum())
    # Faces wholly on one side are kept as they were, UVs and all.
    for sign, half, caps in ((1, result.upper, result.upper_cap_faces), (-1, result.lower, result.lower_cap_faces)):
        whole = np.flatnonzero(np.minimum.reduceat(corner_side * sign, starts) > 0)
        source = half.attributes["source_face"].data
        kept = np.setdiff1d(np.flatnonzero(np.isin(source, whole)), caps)
        assert np.array_equal(np.sort(source[kept]), whole)
        uv, input_uv = half.attributes["UVMap"].data, mesh.attributes["UVMap"].data
        for face in kept.tolist():
            original = int(source[face])
            assert half.face_sizes[face] == 4
            lo, hi = half.face_offsets[face], half.face_offsets[face + 1]
            np.testing.assert_array_equal(
                uv[lo:hi], input_uv[mesh.face_offsets[original] : mesh.face_offsets[original + 1]]
            )


# -- rims in the plane ---------------------------------------------------------------------


def tube(vertices: int = 16) -> MeshData:
    """A cylinder's side without its two end caps: open at z = -1 and z = 1."""
    closed = cylinder(vertices)
    return MeshData.from_pydata(closed.positions, [f for f in closed.faces() if len(f) == 4])


def test_an_open_tube_cut_at_its_open_end_is_left_as_it_was():
    mesh = tube()
    result = slice_mesh(mesh, (0.0, 0.0, 1.0), (0, 0, 1))
    assert result.missed and result.lower is mesh
    assert len(result.upper_cap_faces) == len(result.lower_cap_faces) == 0


def test_an_open_tube_cut_at_its_open_end_keeps_its_rim_beside_a_solid_that_is_capped():
    mesh = join_meshes(tube(), MeshData(cube().positions + [3.0, 0.0, 1.0], cube().corner_verts, cube().face_offsets))
    result = slice_mesh(mesh, (0.0, 0.0, 1.0), (0, 0, 1))
    assert result.cap_loops == 1 and result.open_chains == 0
    assert boundary_edge_count(result.upper) + boundary_edge_count(result.lower) == boundary_edge_count(mesh) == 32
    assert boundary_edge_count(result.lower) == 32  # both rims of the tube
    assert len(result.upper_cap_faces) == len(result.lower_cap_faces) == 1  # the cube's square only


def test_a_shell_whose_hole_rim_lies_in_the_plane_keeps_its_rim():
    sphere = uv_sphere(16, 8)
    z = sphere.positions[:, 2]
    faces = [f for f in sphere.faces() if not (z[f].min() > -1e-12 and z[f].max() < 0.5)]  # a band above z = 0
    mesh = MeshData.from_pydata(sphere.positions, faces)
    result = slice_mesh(mesh, (0.0, 0.0, 0.0), (0, 0, 1))
    assert result.cap_loops == 0 and result.open_chains == 0
    assert boundary_edge_count(result.upper) + boundary_edge_count(result.lower) == boundary_edge_count(mesh) == 32
    assert total_area(result.upper) + total_area(result.lower) == pytest.approx(total_area(mesh), rel=1e-12)


# -- flat sheets -----------------------------------------------------------------------------


@pytest.mark.parametrize("normal", [(0, 0, 1), (0, 0, -1)])
def test_a_flat_sheet_cut_by_its_own_plane_comes_back_unchanged(normal):
    mesh = open_grid(4, 3)
    result = slice_mesh(mesh, (5.0, -7.0, 0.0), normal)
    assert result.missed and result.crossings == 0
    assert (result.lower if normal[2] > 0 else result.upper) is mesh  # a face facing the normal tops the lower half
    assert len(result.upper_cap_faces) == len(result.lower_cap_faces) == 0
    assert total_area(result.upper) + total_area(result.lower) == pytest.approx(total_area(mesh), rel=1e-15)


def test_a_sheet_folded_in_the_plane_both_ways_is_split_without_caps():
    # Two sheets in the plane facing opposite ways: one goes to each half, and neither gets a cap.
    down = open_grid(2, 2)
    down = MeshData.from_pydata(down.positions + [3.0, 0.0, 0.0], [f[::-1] for f in down.faces()])
    mesh = join_meshes(open_grid(2, 2), down)
    result = slice_mesh(mesh, (0.0, 0.0, 0.0), (0, 0, 1))
    assert not result.missed
    assert len(result.upper_cap_faces) == len(result.lower_cap_faces) == 0
    assert total_area(result.upper) == total_area(result.lower) == pytest.approx(4.0)
