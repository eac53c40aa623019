"""Moving planes and points between world and object space.

The plane is brought into the object's space, not the vertices into the
world's: one point and one normal move instead of every vertex, and the
halves stay in the object's own coordinates. Under non-uniform scale a normal
moves by the inverse transpose of the matrix.

Meshes far from unit size are scaled by a power of two for the arithmetic and
back after it: that changes only the floats' exponents, so no coordinate loses
a bit, and products such as volumes neither overflow nor underflow.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import ArrayLike

from .mesh_data import MeshData

# Largest coordinates between 2**-20 and 2**64 are cut as they are; the slicer's
# few absolute thresholds hold from about 1e-9 to 1e60 (docs/input.md).
UNSCALED_EXPONENTS = range(-19, 65)

Cut = TypeVar("Cut", bound=Callable[..., Any])


def as_matrix(matrix: ArrayLike) -> np.ndarray:
    """A 4x4 float64 array from a mathutils.Matrix, nested lists or an array."""
    m = np.array(matrix, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"expected a 4x4 matrix, got shape {m.shape}")
    return m


def plane_to_local(matrix_world: ArrayLike, point: ArrayLike, normal: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The world plane (point, normal) in the object space of `matrix_world`; the normal comes out unit length."""
    m = as_matrix(matrix_world)
    linear = m[:3, :3]
    if abs(determinant(linear)) < 1e-30:
        raise ValueError("the object's transform is singular (a zero scale); it cannot be sliced")
    p = inverse3(linear) @ (np.asarray(point, dtype=np.float64) - m[:3, 3])
    normal = np.asarray(normal, dtype=np.float64)
    largest = float(np.abs(normal).max()) if normal.size else 0.0
    n = linear.T @ (normal / largest if largest > 0 else normal)  # scaled first: no length overflows
    return p, n / np.linalg.norm(n)


# 3x3 determinants and inverses are written out: LAPACK's call wakes its thread pool, which costs milliseconds
# per call on a busy machine (2-9 ms measured under load) for nine numbers.


def determinant(linear: ArrayLike) -> float:
    """The determinant of a 3x3 matrix."""
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(linear, dtype=np.float64).tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def inverse3(linear: ArrayLike) -> np.ndarray:
    """The inverse of a non-singular 3x3 matrix, by its cofactors."""
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(linear, dtype=np.float64).tolist()
    cofactors = np.array(
        [
            [e * i - f * h, c * h - b * i, b * f - c * e],
            [f * g - d * i, a * i - c * g, c * d - a * f],
            [d * h - e * g, b * g - a * h, a * e - b * d],
        ]
    )
    return cofactors / determinant(linear)


def transform_points(matrix: ArrayLike, points: ArrayLike) -> np.ndarray:
    m = as_matrix(matrix)
    return np.asarray(points, dtype=np.float64) @ m[:3, :3].T + m[:3, 3]


def translation(offset: ArrayLike) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = offset
    return m


def unit_exponent(values: np.ndarray, always: bool = False) -> int:
    """The power of two k that brings the largest magnitude in `values` into [1/2, 1).

    0 when that magnitude is already within `UNSCALED_EXPONENTS` (unless
    `always`), and for empty, zero or non-finite values.
    """
    if not isinstance(values, np.ndarray) or values.dtype.kind != "f" or not values.size:
        return 0
    largest = max(-float(values.min()), float(values.max()))
    if not 0.0 < largest < math.inf:
        return 0
    exponent = math.frexp(largest)[1]
    return 0 if exponent in UNSCALED_EXPONENTS and not always else -exponent


def at_unit_scale(cut: Cut) -> Cut:
    """Let `cut(mesh, plane_point, plane_normal, **options)` see a mesh far from unit size at unit size.

    The mesh and the plane point are scaled by one power of two, and the halves
    scaled back: they are the halves of the same cut at unit size, scaled
    exactly. World-space cap UVs stay the same, as the `uv_matrix` translation
    and `cap_uv_size` are scaled with the mesh. Anything the cut would refuse
    is passed on unscaled, for its message.
    """

    @functools.wraps(cut)
    def scaled_cut(mesh: MeshData, plane_point: ArrayLike, plane_normal: ArrayLike, **options: Any) -> Any:
        exponent = unit_exponent(mesh.positions)
        try:
            point = np.asarray(plane_point, dtype=np.float64)
            matrix = np.array(np.eye(4) if options.get("uv_matrix") is None else options["uv_matrix"], np.float64)
            uv_size = float(options.get("cap_uv_size", 1.0))
        except (TypeError, ValueError):
            exponent = 0
        if (
            not exponent
            or point.shape != (3,)
            or not np.isfinite(point).all()
            or matrix.shape != (4, 4)
            or not 0.0 < uv_size < math.inf
        ):
            return cut(mesh, plane_point, plane_normal, **options)
        scaled = replace(mesh, positions=np.ldexp(mesh.positions, exponent))
        # World positions of the scaled mesh come out scaled the same way, and so does the UV unit.
        matrix[:3, 3] = np.ldexp(matrix[:3, 3], exponent)
        result = cut(
            scaled,
            np.ldexp(point, exponent),
            plane_normal,
            **{**options, "uv_matrix": matrix, "cap_uv_size": float(np.ldexp(uv_size, exponent))},
        )

        def back(half: MeshData) -> MeshData:
            if half is scaled:  # a plane that misses gives the input itself as one half
                return mesh
            return half.moved(np.ldexp(half.positions, -exponent))  # the cut's own

        return replace(result, upper=back(result.upper), lower=back(result.lower))

    return cast(Cut, scaled_cut)  # functools.wraps keeps the signature
