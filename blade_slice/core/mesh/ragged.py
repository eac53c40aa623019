"""Faces as runs of corners, and pairs of indices as one integer: the array idioms the core shares.

A mesh's faces are one ragged array: face i's corners are
`face_offsets[i]:face_offsets[i + 1]`. These helpers go between the runs and
their elements without Python loops, and turn unordered pairs (edges) into
single integers that sort, compare and `np.unique` like any other.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def offsets_from_sizes(sizes: ArrayLike) -> np.ndarray:
    """Where each run starts, with the total at the end: `[0, s0, s0 + s1, ...]` (int64)."""
    sizes = np.asarray(sizes, dtype=np.int64).reshape(-1)
    offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    sizes.cumsum(out=offsets[1:])
    return offsets


def corner_faces(face_offsets: np.ndarray) -> np.ndarray:
    """For each corner, the index of its face."""
    return np.repeat(np.arange(len(face_offsets) - 1, dtype=np.int64), np.diff(face_offsets))


def corners_of_faces(face_offsets: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All corners of the given faces (in order), the position in `faces` each belongs to, and their offsets."""
    sizes = (face_offsets[faces + 1] - face_offsets[faces]).astype(np.int64)
    offsets = offsets_from_sizes(sizes)
    corners = (face_offsets[faces].astype(np.int64) - offsets[:-1]).repeat(sizes) + np.arange(int(offsets[-1]))
    return corners, np.arange(len(faces)).repeat(sizes), offsets


def fan_corners(face_offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three corners of each triangle of each face's fan from its first corner, in face order, for a run of
    faces whose corners are `face_offsets[0]` to `face_offsets[-1]` (a mesh's offsets, or a slice of them).

    Every corner but a face's first and last is the middle corner of one triangle of its fan.
    """
    begin = int(face_offsets[0])
    bounds = np.zeros(int(face_offsets[-1]) - begin + 1, dtype=bool)
    bounds[face_offsets - begin] = True
    second = np.flatnonzero(~(bounds[:-1] | bounds[1:]))
    second += begin
    first = np.repeat(face_offsets[:-1], face_offsets[1:] - face_offsets[:-1] - 2)
    return first, second, second + 1


def leading_triangles(face_offsets: np.ndarray) -> int:
    """How many faces from the first are triangles: face k's offset is 3k up to there, and beyond it more (no
    face has fewer than 3 corners), so a bisection finds it without reading every offset."""
    offset = face_offsets.item  # a Python int: indexing gives a numpy scalar, several times slower to compare
    low, high = 0, len(face_offsets) - 1
    while low < high:
        middle = (low + high + 1) // 2
        if offset(middle) == 3 * middle:
            low = middle
        else:
            high = middle - 1
    return low


def next_corners(face_offsets: np.ndarray) -> np.ndarray:
    """For each corner, the index of the next corner around its face."""
    n = int(face_offsets[-1])
    following = np.arange(1, n + 1, dtype=np.int64)
    if n:
        following[face_offsets[1:] - 1] = face_offsets[:-1]
    return following


def next_corner_of(face_offsets: np.ndarray, corners: np.ndarray, faces: np.ndarray | None = None) -> np.ndarray:
    """The next corner around its face of each of a few `corners` (their `faces`, when known, saves a search)."""
    if faces is None:
        faces = np.searchsorted(face_offsets, corners, side="right") - 1
    following = corners + 1
    wrap = following == face_offsets[faces + 1]
    following[wrap] = face_offsets[faces[wrap]]
    return following


def pair_keys(a: ArrayLike, b: ArrayLike, span: int) -> np.ndarray:
    """One int64 per unordered pair `{a[k], b[k]}` of indices below `span`: equal pairs, equal keys."""
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    return np.minimum(a, b) * span + np.maximum(a, b)


def pairs_of_keys(keys: np.ndarray, span: int) -> np.ndarray:
    """The (k, 2) pairs (low, high) that `pair_keys` made the keys of."""
    return np.column_stack(np.divmod(keys, span))
