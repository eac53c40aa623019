"""`core.mesh.convex.hull_halves` and `inherited_hull_fits`: a convex piece's pieces take their hulls from its hull.

What a collider needs of a handed-down hull: it is closed and convex, it holds
every vertex of its piece (cut after cut), it keeps the cap as a face, and a
hull that no longer matches its piece is refused.
"""

from __future__ import annotations

import numpy as np
import pytest

from blade_slice.core import slice_mesh
from blade_slice.core.mesh import convex
from blade_slice.core.mesh.mass import is_closed, volume_and_center
from blade_slice.core.mesh.mesh_data import MeshData
from tests.support import primitives, quickhull


def unit(vector) -> np.ndarray:
    return np.asarray(vector, dtype=np.float64) / np.linalg.norm(vector)


def enclosing_hull(mesh: MeshData) -> MeshData:
    hull = convex.hull_mesh(
        convex.enclosing_hull_points(mesh.positions, quickhull.hull_triangles), quickhull.hull_triangles
    )
    assert hull is not None
    return hull


def farthest_outside(hull: MeshData, points: np.ndarray) -> float:
    """How far the farthest of `points` lies outside the convex `hull`, in the points' size (<= 0: all inside)."""
    distances = quickhull.convex_hull(hull.positions.astype(np.float64)).signed_distances(points)
    return float(distances.max()) / float(np.ptp(points, axis=0).max())


def cut_pair(mesh: MeshData, hull: MeshData, point, normal):
    """The mesh's and its hull's halves by one plane, (upper, lower) each."""
    cut = slice_mesh(mesh, point, normal)
    halves = convex.hull_halves(hull, np.asarray(point, np.float64), unit(normal))
    assert halves is not None
    return (cut.upper, cut.lower), halves


@pytest.mark.parametrize("seed", range(4))
def test_the_halves_of_a_hull_hold_the_halves_of_its_piece_cut_after_cut(seed):
    rng = np.random.default_rng(seed)
    piece = primitives.uv_sphere(72, 70, triangulate=True)
    hull = enclosing_hull(piece)
    sphere_volume = volume_and_center(piece)[0]
    for _ in range(3):  # each time the larger half, as a stroke cuts a piece again
        normal = unit(rng.normal(size=3))
        point = rng.normal(size=3) * 0.2 + piece.positions.mean(axis=0)
        pieces, hulls = cut_pair(piece, hull, point, normal)
        for half, half_hull, side in zip(pieces, hulls, (1.0, -1.0)):
            assert is_closed(half_hull)
            assert farthest_outside(half_hull, half.positions.astype(np.float64)) <= 1e-7
            # The hull's cap is the cut's: no corner beyond the plane on its own side.
            size = float(np.ptp(half.positions, axis=0).max())
            assert ((half_hull.positions - point) @ normal * side).min() >= -1e-9 * size
            # A chunk fits its handed-down hull; a thin slice of a big hull may not (it then gets its own).
            if abs(volume_and_center(half)[0]) > 0.2 * sphere_volume:
                assert convex.inherited_hull_fits(half_hull, half)
        whole = volume_and_center(hull)[0]
        assert sum(volume_and_center(h)[0] for h in hulls) == pytest.approx(whole, rel=1e-9)
        larger = int(np.argmax([h.num_vertices for h in pieces]))
        piece, hull = pieces[larger], hulls[larger]


def test_a_handed_down_hull_fits_a_round_piece_as_closely_as_its_own():
    piece = primitives.uv_sphere(72, 70, triangulate=True)
    (half, _), (half_hull, _) = cut_pair(piece, enclosing_hull(piece), (0.1, 0.0, 0.0), (1.0, 0.2, 0.1))
    own = abs(volume_and_center(half)[0])
    handed_down = volume_and_center(half_hull)[0] / own
    fresh = volume_and_center(enclosing_hull(half))[0] / own
    assert 1.0 < handed_down < 1.0 + convex.INHERITED_FIT
    assert handed_down < fresh + 0.005


def test_a_hull_moved_with_its_piece_fits_and_one_moved_apart_does_not():
    piece = primitives.uv_sphere(72, 70, triangulate=True)
    (_, half), (_, half_hull) = cut_pair(piece, enclosing_hull(piece), (0.0, 0.0, 0.2), (0.0, 0.3, 1.0))
    center = volume_and_center(half)[1]
    centred = half.moved(half.positions - center)
    assert convex.inherited_hull_fits(half_hull.moved(half_hull.positions - center), centred)
    assert not convex.inherited_hull_fits(half_hull, centred)  # not moved with it: it no longer spans the piece


def test_a_hull_loose_about_its_piece_or_smaller_than_it_is_refused():
    piece = primitives.uv_sphere(72, 70, triangulate=True)
    hull = enclosing_hull(piece)
    (_, lower), (_, lower_hull) = cut_pair(piece, hull, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert convex.inherited_hull_fits(lower_hull, lower)
    assert not convex.inherited_hull_fits(hull, lower)  # the whole sphere's hull for half of it
    shrunk = lower_hull.moved(lower_hull.positions * 0.99)
    assert not convex.inherited_hull_fits(shrunk, lower)  # holds less than the piece: it was edited
    # A volume given by the caller is the one compared.
    own = abs(volume_and_center(lower)[0])
    assert not convex.inherited_hull_fits(lower_hull, lower, volume=own * 0.5)


def test_a_plane_that_misses_the_hull_gives_no_halves():
    hull = enclosing_hull(primitives.uv_sphere(32, 16))
    assert convex.hull_halves(hull, np.array([0.0, 0.0, 5.0]), np.array([0.0, 0.0, 1.0])) is None


def test_flat_points_have_no_hull_mesh():
    flat = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    assert convex.hull_mesh(flat, quickhull.hull_triangles) is None
