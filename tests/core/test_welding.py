"""Welding by position and connected components, on their own."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from blade_slice.core.mesh.welding import connected_labels, position_classes


def brute_force_classes(points, tolerance):
    """Lowest index of each point's class, by comparing every pair (small inputs only)."""
    n = len(points)
    labels = list(range(n))
    close = np.abs(points[:, None, :] - points[None, :, :]).max(axis=2) <= tolerance
    changed = True
    while changed:
        changed = False
        for i in range(n):
            low = min(labels[j] for j in np.flatnonzero(close[i]).tolist())
            if low < labels[i]:
                labels[i] = low
                changed = True
        for i in range(n):
            if labels[labels[i]] != labels[i]:
                labels[i] = labels[labels[i]]
                changed = True
    return np.array(labels)


def test_exact_duplicates_and_float32_neighbours_are_one_point():
    base = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    nudged = np.nextafter(base.astype(np.float32), np.float32(2)).astype(np.float64)
    points = np.concatenate([base, base, nudged, [[-0.0, 0.0, 0.0]]])
    labels = position_classes(points, 1e-6)
    np.testing.assert_array_equal(labels, [0, 1, 2] * 3 + [0])
    # without a tolerance only the exact duplicates (and -0.0 = 0.0) are one
    np.testing.assert_array_equal(position_classes(points, 0.0), [0, 1, 2, 0, 1, 2, 6, 7, 8, 0])


def test_points_kept_apart_are_not_welded_to_each_other():
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 0.0, 1e-9]])
    np.testing.assert_array_equal(position_classes(points, 1e-6, apart=np.array([[1, 0], [2, 3]])), [0, 1, 2, 3])
    np.testing.assert_array_equal(position_classes(points, 1e-6), [0, 0, 2, 2])


@given(st.integers(0, 2**32 - 1), st.integers(1, 60), st.sampled_from([0.0, 1e-3, 0.05]))
def test_classes_match_the_all_pairs_answer(seed, count, tolerance):
    rng = np.random.default_rng(seed)
    # Points on a coarse grid with small jitter: many near and exact duplicates.
    points = rng.integers(0, 4, (count, 3)) * 0.1 + rng.choice([0.0, 1e-4, 0.02], (count, 3))
    np.testing.assert_array_equal(position_classes(points, tolerance), brute_force_classes(points, tolerance))


def test_a_large_cluster_of_duplicates_is_one_point_without_comparing_all_pairs():
    # Flat shading gives the pole of a UV sphere one vertex per face around it.
    points = np.concatenate([np.zeros((5000, 3)), np.random.default_rng(1).random((5000, 3)) + 1.0])
    labels = position_classes(points, 1e-9)
    assert np.all(labels[:5000] == 0)
    assert len(np.unique(labels)) == 5001


def test_connected_labels_name_each_component_by_its_lowest_node():
    # A long path given in an order that makes hooking slow, a cycle and a lone node.
    n = 1000
    order = np.random.default_rng(0).permutation(n - 1)
    a, b = order, order + 1
    labels = connected_labels(n + 4, np.concatenate([a, [n, n + 1, n + 2]]), np.concatenate([b, [n + 1, n + 2, n]]))
    np.testing.assert_array_equal(labels, [0] * n + [n, n, n, n + 3])
