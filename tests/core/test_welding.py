"""Welding by position and connected components, on their own."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from blade_slice.core.mesh.welding import connected_components, connected_labels, position_classes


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


def _components_by_search(count, a, b):
    """The lowest node of each node's component, by a plain graph search (the reference)."""
    neighbours = [[] for _ in range(count)]
    for x, y in zip(a.tolist(), b.tolist()):
        neighbours[x].append(y)
        neighbours[y].append(x)
    label = [-1] * count
    for start in range(count):  # in node order: each component is first reached at its lowest node
        if label[start] < 0:
            label[start], stack = start, [start]
            while stack:
                for other in neighbours[stack.pop()]:
                    if label[other] < 0:
                        label[other] = start
                        stack.append(other)
    return np.array(label)


@pytest.mark.parametrize("seed", range(6))
def test_connected_labels_of_runs_of_consecutive_nodes_and_the_links_between_them(seed):
    """Links i-(i+1) join runs by a running count, with gaps between runs; links between runs repeat (as
    a ring's edges to the next ring do), leave one node for many in a row, come either way round, and some
    link a node to itself."""
    rng = np.random.default_rng(seed)
    count = int(rng.integers(50, 400))
    starts = rng.choice(count - 1, size=int(rng.integers(1, count // 2)), replace=False)
    far_a = rng.integers(0, count, size=int(rng.integers(0, count // 3)))
    far_b = np.where(rng.random(len(far_a)) < 0.1, far_a, rng.integers(0, count, size=len(far_a)))
    hub = int(rng.integers(0, count))  # one node linked to many in a row: one run, many others
    spokes = rng.integers(0, count, size=int(rng.integers(1, 20)))
    a = np.concatenate([starts, np.repeat(far_a, 3), np.full(len(spokes), hub)])
    b = np.concatenate([starts + 1, np.repeat(far_b, 3), spokes])
    flip = rng.random(len(a)) < 0.5
    a, b = np.where(flip, b, a), np.where(flip, a, b)
    order = rng.permutation(len(a)) if seed % 2 else np.arange(len(a))
    np.testing.assert_array_equal(connected_labels(count, a[order], b[order]), _components_by_search(count, a, b))
    assert len(connected_labels(0, np.zeros(0, int), np.zeros(0, int))) == 0


@pytest.mark.parametrize("seed", range(3))
def test_components_of_many_links_read_in_blocks(seed):
    """Tens of thousands of links (read a block at a time), as a mesh numbered in runs with links between them
    and nodes left alone: each node's component, the components' lowest nodes and their order."""
    rng = np.random.default_rng(seed)
    count = 20_000
    runs = np.flatnonzero(rng.random(count - 1) < 0.8)
    far = rng.integers(0, count, size=(int(rng.integers(2_000, 12_000)), 2))
    a = np.concatenate([runs, far[:, 0], far[:, 0]])
    b = np.concatenate([runs + 1, far[:, 1], far[:, 1]])
    order = rng.permutation(len(a))
    a, b = a[order].astype(np.int32), b[order].astype(np.int32)
    expected = _components_by_search(count, a, b)
    components = connected_components(count, a, b)
    np.testing.assert_array_equal(connected_labels(count, a, b), expected)
    np.testing.assert_array_equal(components.roots, np.unique(expected))
    np.testing.assert_array_equal(components.roots[components.per_node()], expected)
    assert not components.single
    assert connected_components(count, np.arange(count - 1), np.arange(1, count)).single
