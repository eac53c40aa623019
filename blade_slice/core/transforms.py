"""Moving planes and points between world and object space.

The plane is brought into the object's space, not the vertices into the
world's: one point and one normal move instead of every vertex, and the
halves stay in the object's own coordinates. Under non-uniform scale a normal
moves by the inverse transpose of the matrix.
"""

from __future__ import annotations

import numpy as np


def as_matrix(matrix) -> np.ndarray:
    """A 4x4 float64 array from a mathutils.Matrix, nested lists or an array."""
    m = np.array(matrix, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"expected a 4x4 matrix, got shape {m.shape}")
    return m


def plane_to_local(matrix_world, point, normal) -> tuple[np.ndarray, np.ndarray]:
    """The world plane (point, normal) in the object space of `matrix_world`; the normal comes out unit length."""
    m = as_matrix(matrix_world)
    linear = m[:3, :3]
    if abs(np.linalg.det(linear)) < 1e-30:
        raise ValueError("the object's transform is singular (a zero scale); it cannot be sliced")
    inverse = np.linalg.inv(m)
    p = inverse[:3, :3] @ np.asarray(point, dtype=np.float64) + inverse[:3, 3]
    n = linear.T @ np.asarray(normal, dtype=np.float64)
    return p, n / np.linalg.norm(n)


def transform_points(matrix, points: np.ndarray) -> np.ndarray:
    m = as_matrix(matrix)
    return np.asarray(points, dtype=np.float64) @ m[:3, :3].T + m[:3, 3]


def translation(offset) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = offset
    return m
