"""Chaining directed edges into loops, on its own: one loop per region, coincident loops kept apart,
open chains counted, walks split where they pass a node twice."""

import numpy as np
import pytest

from blade_slice.core.slice.loops import points_in_polygon, signed_area, split_at_repeats, trace_loops, winding_numbers


def chain(nodes):
    """Directed edges around `nodes` in order, closing the loop: (src, dst)."""
    nodes = np.asarray(nodes)
    return nodes, np.roll(nodes, -1)


def traced(src, dst, xy, src_vertex=None, dst_vertex=None):
    return trace_loops(src, dst, xy[src], xy[dst], src_vertex, dst_vertex)


SQUARE_XY = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_a_square_is_one_loop_in_walking_order():
    src, dst = chain([0, 1, 2, 3])
    order = np.array([2, 0, 3, 1])  # edges given out of order
    loops, open_chains = traced(src[order], dst[order], SQUARE_XY)
    assert open_chains == 0 and len(loops) == 1
    walked = src[order][loops[0]].tolist()
    k = walked.index(0)
    assert walked[k:] + walked[:k] == [0, 1, 2, 3]


def test_the_ends_vertices_come_both_or_not_at_all():
    # Where two squares touch, a way in picks its way out by vertex: that needs the vertices of both ends.
    xy = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [2, 1], [2, 2], [1, 2]], float)
    src, dst = (np.concatenate(pair) for pair in zip(chain([0, 1, 2, 3]), chain([2, 4, 5, 6])))
    for src_vertex, dst_vertex in ((src, None), (None, dst)):
        with pytest.raises(ValueError, match="both src_vertex and dst_vertex"):
            traced(src, dst, xy, src_vertex, dst_vertex)
    loops, open_chains = traced(src, dst, xy, src, dst)
    assert open_chains == 0 and sorted(len(loop) for loop in loops) == [4, 4]


def test_two_squares_touching_at_a_corner_are_walked_one_region_at_a_time():
    # 0-1-2-3 and 2-4-5-6 share node 2; each region is on the left of its edges.
    xy = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [2, 1], [2, 2], [1, 2]], float)
    s1, d1 = chain([0, 1, 2, 3])
    s2, d2 = chain([2, 4, 5, 6])
    loops, open_chains = traced(np.concatenate([s1, s2]), np.concatenate([d1, d2]), xy)
    assert open_chains == 0
    assert sorted(len(loop) for loop in loops) == [4, 4]
    for loop in loops:
        assert set(np.asarray(loop) < 4) in ({True}, {False})  # no loop mixes the two squares


def test_coincident_loops_stay_apart_and_keep_their_own_vertices():
    # Two copies of one square: the same nodes, vertices 0..3 and 10..13.
    s, d = chain([0, 1, 2, 3])
    src, dst = np.concatenate([s, s]), np.concatenate([d, d])
    src_vertex = np.concatenate([s, s + 10])
    dst_vertex = np.concatenate([d, d + 10])
    loops, open_chains = traced(src, dst, SQUARE_XY, src_vertex, dst_vertex)
    assert open_chains == 0 and len(loops) == 2
    for loop in loops:
        assert len(np.unique(src_vertex[loop] >= 10)) == 1


def test_open_chains_are_counted_once_each():
    xy = np.array([[k, k % 2] for k in range(12)], float)
    path_a = (np.array([0, 1, 2]), np.array([1, 2, 3]))
    path_b = (np.array([5]), np.array([6]))
    square = chain([8, 9, 10, 11])
    src = np.concatenate([path_a[0], path_b[0], square[0]])
    dst = np.concatenate([path_a[1], path_b[1], square[1]])
    xy[8:12] = SQUARE_XY + 20
    loops, open_chains = traced(src, dst, xy)
    assert len(loops) == 1 and len(loops[0]) == 4
    assert open_chains == 2
    # a node with two ways in and one way out leaves one of the two chains open
    loops, open_chains = traced(np.array([0, 4, 1]), np.array([1, 1, 2]), xy)
    assert loops == [] and open_chains == 2


def test_a_walk_through_a_node_twice_splits_into_simple_loops():
    nodes = [0, 1, 2, 3, 1, 4, 5]
    parts = split_at_repeats(nodes)
    assert sorted(sorted(nodes[k] for k in part) for part in parts) == [[0, 1, 4, 5], [1, 2, 3]]
    assert split_at_repeats([0, 1, 2]) == [[0, 1, 2]]


def test_signed_area_and_points_in_polygon():
    assert signed_area(SQUARE_XY) == 1.0
    assert signed_area(SQUARE_XY[::-1]) == -1.0
    c_shape = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 2], [3, 2], [3, 3], [0, 3]], float)
    points = np.array([[0.5, 1.5], [2.0, 1.5], [2.0, 0.5], [4.0, 0.5]])
    np.testing.assert_array_equal(points_in_polygon(points, c_shape), [True, False, True, False])


def test_winding_numbers_count_turns_and_their_direction():
    angles = np.pi / 2 + np.arange(5) * 4 * np.pi / 5
    pentagram = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # winds twice round its centre
    points = np.array([[0.0, 0.0], [0.0, 0.6], [0.0, 2.0]])
    np.testing.assert_array_equal(winding_numbers(points, pentagram), [2, 1, 0])
    np.testing.assert_array_equal(winding_numbers(points, pentagram[::-1]), [-2, -1, 0])
    # The even-odd rule sees the doubly wound centre as outside.
    np.testing.assert_array_equal(points_in_polygon(points, pentagram), [False, True, False])
