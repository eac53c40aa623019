"""The ragged-array helpers on small hand-checked cases."""

import numpy as np

from blade_slice.core.mesh.ragged import (
    corner_faces,
    corners_of_faces,
    fan_corners,
    leading_triangles,
    next_corner_of,
    next_corners,
    offsets_from_sizes,
    pair_keys,
    pairs_of_keys,
)

# A triangle, a quad and a pentagon: corners 0-2, 3-6, 7-11.
OFFSETS = np.array([0, 3, 7, 12])


def test_offsets_are_the_running_total_of_the_sizes():
    np.testing.assert_array_equal(offsets_from_sizes([3, 4, 5]), OFFSETS)
    np.testing.assert_array_equal(offsets_from_sizes([]), [0])
    assert offsets_from_sizes(np.array([2], np.int32)).dtype == np.int64


def test_corners_know_their_face_and_the_next_corner_round_it():
    np.testing.assert_array_equal(corner_faces(OFFSETS), [0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 2])
    np.testing.assert_array_equal(next_corners(OFFSETS), [1, 2, 0, 4, 5, 6, 3, 8, 9, 10, 11, 7])
    np.testing.assert_array_equal(next_corners(np.array([0])), [])
    corners = np.array([2, 5, 6, 11])
    np.testing.assert_array_equal(next_corner_of(OFFSETS, corners), next_corners(OFFSETS)[corners])
    np.testing.assert_array_equal(next_corner_of(OFFSETS, corners, np.array([0, 1, 1, 2])), [0, 6, 3, 7])


def test_corners_of_chosen_faces_come_in_their_order():
    corners, position, offsets = corners_of_faces(OFFSETS, np.array([2, 0]))
    np.testing.assert_array_equal(corners, [7, 8, 9, 10, 11, 0, 1, 2])
    np.testing.assert_array_equal(position, [0, 0, 0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(offsets, [0, 5, 8])


def test_pair_keys_ignore_order_and_decode_to_low_high():
    keys = pair_keys([3, 1, 7], [1, 3, 0], 10)
    assert keys[0] == keys[1] != keys[2]
    np.testing.assert_array_equal(pairs_of_keys(keys, 10), [[1, 3], [1, 3], [0, 7]])
    assert pair_keys([2**20], [2**21], 2**32)[0] == 2**52 + 2**21  # int64, no int32 overflow


def test_leading_triangles_counts_the_run_of_triangles_from_the_first_face():
    assert leading_triangles(OFFSETS) == 1
    assert leading_triangles(np.array([0])) == 0  # no faces
    for lead in range(6):
        for after in ([], [4], [4, 3], [5, 3, 3]):
            sizes = [3] * lead + after
            assert leading_triangles(offsets_from_sizes(sizes)) == lead, sizes


def test_fan_corners_are_each_faces_triangles_from_its_first_corner():
    # The triangle (0 1 2), the quad's (3 4 5) (3 5 6), the pentagon's (7 8 9) (7 9 10) (7 10 11).
    fans = np.stack(fan_corners(OFFSETS), axis=1)
    np.testing.assert_array_equal(fans, [[0, 1, 2], [3, 4, 5], [3, 5, 6], [7, 8, 9], [7, 9, 10], [7, 10, 11]])
    # A run of faces starting later (a slice of the offsets) gives the same corners of those faces.
    np.testing.assert_array_equal(np.stack(fan_corners(OFFSETS[1:]), axis=1), fans[1:])
    assert all(len(corners) == 0 for corners in fan_corners(np.array([5])))  # no faces
