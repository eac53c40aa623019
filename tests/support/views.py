"""Blender-convention view and projection matrices, for views without a viewport (tests, benchmarks)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from blade_slice.core.view.view_plane import _vector3


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> np.ndarray:
    """A view matrix (world to view) for an eye looking at `target`; view -Z is forward."""
    eye = _vector3(eye, "eye")
    forward = _vector3(target, "target") - eye
    side = np.cross(forward, _vector3(up, "up"))
    if np.linalg.norm(forward) == 0.0 or np.linalg.norm(side) < 1e-12 * np.linalg.norm(forward):
        raise ValueError("look_at needs a target away from the eye and an up not along the view")
    forward /= np.linalg.norm(forward)
    side /= np.linalg.norm(side)
    rotation = np.vstack([side, np.cross(side, forward), -forward])
    view = np.eye(4)
    view[:3, :3] = rotation
    view[:3, 3] = -rotation @ eye
    return view


def perspective_projection(left: float, right: float, bottom: float, top: float, near: float, far: float) -> np.ndarray:
    """Blender's `perspective_m4` (an OpenGL frustum); bounds are on the near plane."""
    _check_frustum(left, right, bottom, top, near, far)
    if near <= 0.0:
        raise ValueError(f"perspective near clip must be positive, got {near}")
    width, height, depth = right - left, top - bottom, far - near
    return np.array(
        [
            [2.0 * near / width, 0.0, (right + left) / width, 0.0],
            [0.0, 2.0 * near / height, (top + bottom) / height, 0.0],
            [0.0, 0.0, -(far + near) / depth, -2.0 * far * near / depth],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )


def orthographic_projection(
    left: float, right: float, bottom: float, top: float, near: float, far: float
) -> np.ndarray:
    """Blender's `orthographic_m4` (an OpenGL ortho box)."""
    _check_frustum(left, right, bottom, top, near, far)
    width, height, depth = right - left, top - bottom, far - near
    return np.array(
        [
            [2.0 / width, 0.0, 0.0, -(right + left) / width],
            [0.0, 2.0 / height, 0.0, -(top + bottom) / height],
            [0.0, 0.0, -2.0 / depth, -(far + near) / depth],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _check_frustum(left, right, bottom, top, near, far) -> None:
    if not (right != left and top != bottom and far != near):
        raise ValueError("projection bounds must span a non-empty box")


def view_args(region, region_3d) -> tuple:
    """The view arguments of the core's view functions, read from a region and region_3d as the modal does."""
    return (
        region.width,
        region.height,
        np.array(region_3d.perspective_matrix),
        region_3d.is_perspective,
        np.array(region_3d.view_matrix),
    )
