"""`core.mesh.convex.enclosing_hull_points`: the reduced hull grown by scaling its corners, without a second hull.

What a collider needs of it: every vertex inside (float32 heights included,
far from the origin and at any scale), a cut's cap kept as a face, a cut
can's flat end and cap both kept (the planes' own corners), and no more
corners than reduced points.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blade_slice.core import slice_mesh
from blade_slice.core.mesh import convex
from blade_slice.core.mesh.mass import volume_and_center
from tests.support import primitives, quickhull


def unit(vector) -> np.ndarray:
    return np.asarray(vector, dtype=np.float64) / np.linalg.norm(vector)


def rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
@pytest.mark.parametrize("seed", range(3))
def test_every_vertex_of_a_moved_half_sphere_is_inside_and_the_cap_stays(scale, seed):
    normal = unit(np.random.default_rng(seed).normal(size=3))
    half = slice_mesh(primitives.uv_sphere(72, 70, triangulate=True), (0.1, 0.0, 0.0), normal).upper
    turn, offset = rotation(seed), np.random.default_rng(seed).normal(size=3) * 1e3 * scale
    points = (half.positions.astype(np.float64) * scale) @ turn.T + offset
    corners = convex.enclosing_hull_points(points, quickhull.hull_triangles)
    hull = quickhull.convex_hull(corners)
    size = float(np.ptp(points, axis=0).max())
    assert hull.signed_distances(points).max() <= 1e-6 * size
    assert len(corners) <= convex.ENCLOSING_DIRECTIONS + 6  # its corners are the reduced points, moved
    volume = volume_and_center(half)[0] * scale**3
    assert 1.0 < hull.volume / volume < 1.02
    cap_normal, cap_point = turn @ normal, (turn @ (0.1, 0.0, 0.0)) * scale + offset
    assert ((corners - cap_point) @ cap_normal).min() > -1e-6 * size  # no corner beyond the cap


def test_a_cut_cans_end_and_cap_both_stay():
    can = primitives.cylinder(64, radius=0.5, depth=2.0)  # ends at z = -1 and z = 1
    normal = unit((0.3, 0.1, 1.0))
    half = slice_mesh(can, (0.0, 0.0, 0.2), normal).upper
    points = half.positions.astype(np.float64)
    corners = convex.enclosing_hull_points(points, quickhull.hull_triangles)
    hull = quickhull.convex_hull(corners)
    assert hull.signed_distances(points).max() <= 2e-6
    assert corners[:, 2].max() <= 1.0 + 1e-6  # the flat end
    assert ((corners - (0.0, 0.0, 0.2)) @ normal).min() > -1e-6  # the cap
    assert 1.0 <= hull.volume / volume_and_center(half)[0] < 1.02


def test_a_box_needs_no_push_and_keeps_its_corners():
    box = slice_mesh(primitives.cube(1.0), (0.1, 0.0, 0.0), (1.0, 0.0, 0.0)).upper
    corners = convex.enclosing_hull_points(box.positions, quickhull.hull_triangles)
    assert len(corners) == 8
    assert quickhull.hull_volume(corners) == pytest.approx(0.4 * 1.0 * 1.0, rel=1e-6)


@pytest.mark.parametrize("seed", range(3))
def test_a_piece_cut_twice_keeps_both_caps(seed):
    rng = np.random.default_rng(seed)
    first, second = unit(rng.normal(size=3)), unit(rng.normal(size=3))
    half = slice_mesh(primitives.uv_sphere(100, 100, triangulate=True), (0.0, 0.0, 0.0), first).upper
    piece = slice_mesh(half, (0.05, 0.0, 0.0), second).upper
    points = piece.positions.astype(np.float64)
    corners = convex.enclosing_hull_points(points, quickhull.hull_triangles)
    hull = quickhull.convex_hull(corners)
    assert hull.signed_distances(points).max() <= 1e-6
    assert (corners @ first).min() > -1e-6
    assert ((corners - (0.05, 0.0, 0.0)) @ second).min() > -1e-6
    assert 1.0 < hull.volume / volume_and_center(piece)[0] < 1.02


@pytest.mark.parametrize("seed", range(6))
def test_a_float32_cap_stays_one_plane(seed):
    # A cap stored in float32 (as Blender stores it) is coplanar only within rounding: its thin hull triangles
    # tilt and leave cap points above them. They still count as the cap, so the piece is scaled about it.
    normal = unit(np.random.default_rng(seed).normal(size=3))
    half = slice_mesh(primitives.uv_sphere(72, 70, triangulate=True), (0.05, 0.0, 0.0), normal).lower
    points = half.positions.astype(np.float32).astype(np.float64)
    corners = convex.enclosing_hull_points(points, quickhull.hull_triangles)
    assert len(corners) <= convex.ENCLOSING_DIRECTIONS + 6  # the reduced points moved, not the planes' corners
    assert quickhull.convex_hull(corners).signed_distances(points).max() <= 1e-6
    assert ((corners - (0.05, 0.0, 0.0)) @ normal).max() < 1e-5  # the cap, within its rounding


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 10_000),
    st.floats(0.05, 1.0),
    st.floats(0.05, 1.0),
    st.sampled_from([np.float32, np.float64]),
    st.integers(0, 2),
)
def test_every_point_of_a_cut_cloud_is_inside(seed, thin, flat, dtype, cuts):
    # Points on a random ellipsoid, jittered, cut by up to two random planes (kept: the side below each).
    # A float32 cap is a plane only within rounding: faces pushed by less than the push floor (of the size) stay,
    # and may leave points that far out.
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(3000, 3))
    points /= np.linalg.norm(points, axis=1)[:, None]
    points *= (1.0, thin, flat) * (1.0 + 0.02 * rng.random((3000, 1)))
    for _ in range(cuts):
        normal = unit(rng.normal(size=3))
        heights = points @ normal
        level = float(np.quantile(heights, 0.6))
        points = np.concatenate(
            [points[heights <= level], points[heights > level] - np.outer(heights[heights > level] - level, normal)]
        )
    points = (points @ rotation(seed).T + rng.normal(size=3) * 10.0).astype(dtype).astype(np.float64)
    corners = convex.enclosing_hull_points(points, quickhull.hull_triangles)
    size = float(np.ptp(points, axis=0).max())
    assert quickhull.convex_hull(corners).signed_distances(points).max() <= convex._PUSH_FLOOR * size
