"""`core.convex`: reduced hull points, quickhull volumes and the convex decomposition, without Blender.

The quickhull is checked against its definition (every point below every face,
every vertex an input point) and against exact volumes; the reduced hull
against the full one; the decomposition by what a collider needs: a convex
mesh stays one part, a channel's parts leave its gap open, and the parts'
hulls together cover the mesh.
"""

from __future__ import annotations

import numpy as np
import pytest

from blade_slice.core import convex, primitives
from blade_slice.core.mass import volume_and_center
from blade_slice.core.mesh_data import MeshData

HULL_TOLERANCE = 1e-9
ROUND_TOLERANCE = 0.015  # of the mesh's size: how far a curved mesh's vertices may be outside its reduced hulls


def moved(mesh: MeshData, rotation: np.ndarray, offset) -> MeshData:
    return MeshData(mesh.positions @ rotation.T + np.asarray(offset), mesh.corner_verts, mesh.face_offsets)


def random_rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def box_surface_points(dims, per_edge: int = 9) -> np.ndarray:
    """Points on a box's faces, many of them coplanar, centred at the origin."""
    t = np.linspace(-0.5, 0.5, per_edge)
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1).reshape(-1, 3)
    on_face = (np.abs(grid) == 0.5).any(axis=1)
    return grid[on_face] * np.asarray(dims, dtype=np.float64)


def inside_any(parts: list[np.ndarray], points: np.ndarray, tolerance: float) -> np.ndarray:
    hulls = [convex.convex_hull(p) for p in parts]
    return np.min([h.signed_distances(points) for h in hulls], axis=0) <= tolerance


# -- quickhull ---------------------------------------------------------------


@pytest.mark.parametrize("count, seed", [(5, 0), (30, 1), (300, 2)])
def test_hull_holds_every_point_and_is_made_of_them(count, seed):
    points = np.random.default_rng(seed).normal(size=(count, 3))
    hull = convex.convex_hull(points)
    assert len(hull.triangles) >= 4
    assert np.abs(hull.signed_distances(points)).min() < HULL_TOLERANCE  # faces pass through points
    assert hull.signed_distances(points).max() <= HULL_TOLERANCE
    # Each vertex is one of the input points.
    gaps = np.linalg.norm(hull.vertices[:, None] - points[None], axis=2).min(axis=1)
    assert gaps.max() == 0.0
    # A closed surface: every directed edge appears once and its reverse once.
    t = hull.triangles
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    keys = set(map(tuple, edges.tolist()))
    assert len(keys) == len(edges)
    assert all((b, a) in keys for a, b in keys)
    # Euler: V - E + F = 2 for a triangulated sphere.
    assert len(hull.vertices) - len(edges) // 2 + len(t) == 2


def test_hull_volume_of_a_box_with_coplanar_points_is_exact():
    points = box_surface_points((2.0, 3.0, 0.5))
    hull = convex.convex_hull(points)
    assert hull.volume == pytest.approx(3.0, rel=1e-12)
    assert len(hull.vertices) == 8  # coplanar face points add no vertices


def test_hull_volume_of_a_tetrahedron_and_moved_copies():
    tetra = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]], float)
    inner = np.random.default_rng(3).dirichlet(np.ones(4), size=50) @ tetra
    points = np.concatenate([tetra, inner])
    assert convex.hull_volume(points) == pytest.approx(1.0, rel=1e-12)
    rotation = random_rotation(4)
    assert convex.hull_volume(points @ rotation.T + [1e3, -2e3, 5e2]) == pytest.approx(1.0, rel=1e-9)


@pytest.mark.parametrize("points", [
    np.zeros((0, 3)),
    np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]),
    np.random.default_rng(5).normal(size=(40, 3)) * [1.0, 1.0, 0.0],  # flat
    np.outer(np.linspace(0, 1, 10), [1.0, 2.0, 3.0]),  # collinear
])
def test_degenerate_point_sets_have_no_volume(points):
    hull = convex.convex_hull(points)
    assert len(hull.triangles) == 0
    assert hull.volume == 0.0


# -- reduced hull ------------------------------------------------------------


def test_fibonacci_directions_are_unit_and_spread():
    d = convex.fibonacci_directions(256)
    assert d.shape == (256, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=0.01)
    with pytest.raises(ValueError, match="at least 4"):
        convex.fibonacci_directions(3)


@pytest.mark.parametrize("segments, rings", [(64, 32), (256, 128), (724, 362)])
def test_reduced_hull_of_a_sphere_is_a_few_hundred_points_within_three_percent(segments, rings):
    sphere = primitives.uv_sphere(segments, rings)  # convex: its full hull is itself
    points = convex.reduced_hull_points(sphere.positions)
    assert 200 <= len(points) <= convex.MAX_HULL_POINTS
    assert len(np.unique(points, axis=0)) == len(points)
    # Every reduced point is a vertex of the sphere, so the reduced hull is inscribed.
    assert np.isin(points.view([("", points.dtype)] * 3), sphere.positions.view([("", points.dtype)] * 3)).all()
    # The extremes along the mesh's own axes are kept: a piece lying as it stood rests on its true bottom.
    np.testing.assert_array_equal(points.min(axis=0), sphere.positions.min(axis=0))
    np.testing.assert_array_equal(points.max(axis=0), sphere.positions.max(axis=0))
    volume = volume_and_center(sphere)[0]
    error = (volume - convex.hull_volume(points)) / volume
    assert 0.0 <= error < 0.03


def test_reduced_hull_of_a_tilted_plank_keeps_all_eight_corners():
    # Whitening makes a thin tilted plank as easy as a cube: no corner is lost.
    points = box_surface_points((4.0, 0.2, 0.05), per_edge=41) @ random_rotation(6).T + [3.0, 1.0, -2.0]
    reduced = convex.reduced_hull_points(points)
    assert convex.hull_volume(reduced) == pytest.approx(4.0 * 0.2 * 0.05, rel=1e-9)


def test_reduced_hull_of_a_half_sphere_piece_from_the_slicer():
    from blade_slice.core import slice_mesh
    sphere = primitives.uv_sphere(362, 181, triangulate=True)  # about 130k triangles
    piece = slice_mesh(sphere, (0.1, 0.0, 0.0), (0.3, 0.2, 1.0)).upper
    points = convex.reduced_hull_points(piece.positions)
    volume = volume_and_center(piece)[0]
    assert len(points) <= convex.MAX_HULL_POINTS
    assert 0.0 <= (volume - convex.hull_volume(points)) / volume < 0.03


# -- decomposition -----------------------------------------------------------


def channel() -> MeshData:
    """A C-shaped prism: back wall at x < -0.5, arms above y > 0.5 and below y < -0.5, gap open to +X."""
    return primitives.c_prism(width=2.0, height=2.0, depth=1.0, thickness=0.5, gap=1.0)


def gap_points() -> np.ndarray:
    """A grid filling the channel's gap, kept 5% of the gap's width away from its walls."""
    x = np.linspace(-0.45, 0.95, 8)
    y = np.linspace(-0.45, 0.45, 6)
    z = np.linspace(-0.45, 0.45, 6)
    return np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1).reshape(-1, 3)


@pytest.mark.parametrize("seed", [None, 7])
def test_channel_splits_into_parts_that_leave_its_gap_open(seed):
    mesh = channel()
    points = gap_points()
    if seed is not None:  # tilted and moved: the cuts must follow the principal axes
        rotation = random_rotation(seed)
        mesh, points = moved(mesh, rotation, [2.0, 0.0, 1.0]), points @ rotation.T + [2.0, 0.0, 1.0]
    parts = convex.convex_parts(mesh)
    assert 3 <= len(parts) <= convex.MAX_PARTS
    size = np.ptp(mesh.positions, axis=0).max()
    assert not inside_any(parts, points, 0.0).any()
    assert inside_any(parts, mesh.positions, 1e-9 * size).all()
    volume = volume_and_center(mesh)[0]
    hulls = sum(convex.hull_volume(p) for p in parts)
    assert volume * (1 - 1e-9) <= hulls <= volume * (1 + convex.CONCAVITY)


def test_axis_aligned_channel_is_three_exact_boxes():
    parts = convex.convex_parts(channel())
    assert len(parts) == 3
    assert sum(convex.hull_volume(p) for p in parts) == pytest.approx(2.5, rel=1e-12)


@pytest.mark.parametrize("mesh", [
    primitives.cube(2.0),
    moved(primitives.cylinder(48), random_rotation(8), [0.0, 5.0, 0.0]),
    primitives.uv_sphere(64, 32),
], ids=["cube", "tilted cylinder", "sphere"])
def test_convex_meshes_are_one_part(mesh):
    parts = convex.convex_parts(mesh)
    assert len(parts) == 1
    assert convex.concavity(mesh) <= convex.CONCAVITY
    size = np.ptp(mesh.positions, axis=0).max()
    # A round mesh's reduced hull is inscribed: its vertices are inside within the sagitta (2.2% of a
    # sphere's radius at 256 directions).
    assert inside_any(parts, mesh.positions, ROUND_TOLERANCE * size).all()


def test_torus_parts_cover_it_and_hug_it():
    mesh = primitives.torus(96, 24)  # its full hull holds 1.84x its volume
    assert convex.concavity(mesh) > 0.5
    parts = convex.convex_parts(mesh)
    assert 4 <= len(parts) <= convex.MAX_PARTS
    assert inside_any(parts, mesh.positions, ROUND_TOLERANCE * 2.5).all()
    volume = volume_and_center(mesh)[0]
    hulls = sum(convex.hull_volume(p) for p in parts)
    assert hulls < 1.3 * volume
    # The hole stays open: the axis and a ring around it inside the hole are outside every part.
    angle = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    hole = np.concatenate([np.column_stack([0.5 * np.cos(angle), 0.5 * np.sin(angle), np.zeros(24)]),
                           [[0.0, 0.0, 0.0], [0.0, 0.0, 0.2], [0.0, 0.0, -0.2]]])
    assert not inside_any(parts, hole, 0.0).any()


def test_half_torus_piece_from_the_slicer_follows_its_arc():
    from blade_slice.core import slice_mesh
    piece = slice_mesh(primitives.torus(96, 24), (0.0, 0.0, 0.0), (1.0, 0.2, 0.1)).upper
    volume = volume_and_center(piece)[0]
    parts = convex.convex_parts(piece)
    assert len(parts) >= 3
    assert sum(convex.hull_volume(p) for p in parts) < (1 + convex.CONCAVITY) * volume
    assert inside_any(parts, piece.positions, ROUND_TOLERANCE * 2.5).all()
    assert not inside_any(parts, np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.4, 0.0]]), 0.0).any()


def test_a_big_concave_mesh_is_decomposed_within_the_part_limit():
    mesh = primitives.torus(480, 240)  # 115,200 vertices
    parts = convex.convex_parts(mesh, max_parts=6)
    assert len(parts) == 6
    assert all(4 <= len(p) <= convex.MAX_HULL_POINTS for p in parts)
    assert inside_any(parts, mesh.positions[::37], ROUND_TOLERANCE * 2.5).all()


def test_max_parts_one_gives_the_hull_and_a_sheet_is_one_part():
    assert len(convex.convex_parts(channel(), max_parts=1)) == 1
    sheet = primitives.open_grid(6, 6)
    parts = convex.convex_parts(sheet)
    assert len(parts) == 1
    assert convex.hull_volume(parts[0]) == 0.0


@pytest.mark.parametrize("kwargs, message", [
    ({"max_parts": 0}, "max_parts"),
    ({"max_concavity": -0.1}, "max_concavity"),
    ({"max_concavity": float("nan")}, "max_concavity"),
])
def test_bad_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        convex.convex_parts(channel(), **kwargs)


def test_concavity_of_the_channel():
    # Hull 2 x 2 x 1 = 4, own volume 2.5.
    assert convex.concavity(channel()) == pytest.approx(4.0 / 2.5 - 1.0, rel=1e-12)
