"""Blade strokes drawn in a 3D viewport, turned into world-space geometry.

The viewport comes in as plain arrays, the way Blender exposes it: the WINDOW
region's `width` and `height`, `view_matrix` (world to view),
`perspective_matrix` (projection @ view, world to clip) and `is_perspective`,
e.g. `np.array(region_3d.perspective_matrix)`. Pixel coordinates are region
coordinates: origin at the bottom left, y up (`event.mouse_region_x/y`).

How a screen line becomes a world plane: a world point X has clip coordinates
c = P @ (X, 1) and lands on the pixel p = ((c.x/c.w + 1) W/2, (c.y/c.w + 1) H/2).
A screen line g(p) = r . (p - a) = 0 therefore pulls back to
h(X) = c.w * g(p(X)), which is affine in X, i.e. a world plane:

    h = (r.x W/2) P[0] + (r.y H/2) P[1] + r . (W/2 - a.x, H/2 - a.y) P[3]

This is the same for perspective, orthographic and camera views (in ortho
c.w == 1). The plane contains every view ray through the line (and in
perspective the eye, where c.x = c.y = c.w = 0), and for points in front of the
view (c.w > 0) h has the sign of g. Blender's mesh.bisect builds the same plane
from a cross product of the view vector and the line's world delta
(editmesh_bisect.cc); the pull-back needs no depth and no special cases.

Normal orientation: the plane normal points to the right of the stroke as seen
on screen, looking from `start` to `end`; points drawn right of the stroke have
a positive signed distance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

# Shorter strokes are clicks or jitter: their direction is mostly noise.
MIN_STROKE_PIXELS = 4.0


class StrokeTooShortError(ValueError):
    """The stroke's ends are too close together to define a blade plane."""


@dataclass(frozen=True)
class StrokePlane:
    """A world plane: a point on it and its unit normal, both (3,) float64."""

    point: np.ndarray
    normal: np.ndarray

    def signed_distance(self, points: ArrayLike) -> np.ndarray:
        """Distance of (..., 3) points from the plane, positive on the normal's side."""
        return (np.asarray(points, dtype=np.float64) - self.point) @ self.normal


@dataclass(frozen=True)
class StrokeWedge:
    """The part of the stroke plane that the blade sweeps.

    On the plane it is bounded by the view rays through the stroke's two ends
    and by the near clip plane: in perspective a wedge with its apex at the eye
    (rays through the eye), in orthographic a strip between two parallel lines
    that starts at the near clip plane. `bounds` holds three affine functions
    as rows (unit normal, offset): past the start ray, before the end ray, in
    front of the near clip plane. A point of the plane is in the wedge where
    all three are >= 0. Each bound is the pull-back of a screen line (see the
    module docstring), so it is exact in every kind of view.
    """

    plane: StrokePlane
    bounds: np.ndarray

    @property
    def rows(self) -> np.ndarray:
        """(4, 4) affine functions (normal, offset): the plane's, then the bounds."""
        plane_row = np.append(self.plane.normal, -self.plane.normal @ self.plane.point)
        return np.vstack([plane_row, self.bounds])


def region_to_ray(
    x: ArrayLike,
    y: ArrayLike,
    width: float,
    height: float,
    perspective_matrix: ArrayLike,
    is_perspective: bool,
    view_matrix: ArrayLike,
    *,
    is_camera_view: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """The view ray through region pixel (x, y): (origin, unit direction).

    Same results as `bpy_extras.view3d_utils.region_2d_to_origin_3d` and
    `region_2d_to_vector_3d`: in perspective the origin is the eye; in ortho it
    is on the near clip plane, or on the clip range's middle in camera view
    (`is_camera_view`, i.e. `region_3d.view_perspective == 'CAMERA'`).
    `x` and `y` may be arrays (broadcast together); the results then have
    shape (..., 3).
    """
    ndc_x, ndc_y = _region_to_ndc(x, y, width, height)
    persinv = _inverted(_matrix(perspective_matrix, "perspective_matrix"), "perspective_matrix")
    viewinv = _inverted(_matrix(view_matrix, "view_matrix"), "view_matrix")
    if is_perspective:
        clip = np.stack(np.broadcast_arrays(ndc_x, ndc_y, -0.5, 1.0), axis=-1) @ persinv.T
        origin = np.broadcast_to(viewinv[:3, 3], clip.shape[:-1] + (3,)).copy()
        direction = clip[..., :3] / clip[..., 3:] - origin
    else:
        origin = ndc_x[..., None] * persinv[:3, 0] + ndc_y[..., None] * persinv[:3, 1] + persinv[:3, 3]
        if not is_camera_view:
            origin -= persinv[:3, 2]
        direction = np.broadcast_to(-viewinv[:3, 2], origin.shape).copy()
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    return origin, direction


def world_to_region(points: ArrayLike, width: float, height: float, perspective_matrix: ArrayLike) -> np.ndarray:
    """Region pixels (..., 2) of world points (..., 3), NaN behind a perspective eye.

    Same as `bpy_extras.view3d_utils.location_3d_to_region_2d`.
    """
    _check_region_size(width, height)
    points = np.asarray(points, dtype=np.float64)
    if points.shape[-1:] != (3,):
        raise ValueError(f"points must be (..., 3), got {points.shape}")
    persmat = _matrix(perspective_matrix, "perspective_matrix")
    clip = points @ persmat[:, :3].T + persmat[:, 3]
    w = clip[..., 3:]
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = np.where(w > 0.0, clip[..., :2] / w, np.nan)
    return (ndc + 1.0) * (np.array([width, height], dtype=np.float64) / 2.0)


def stroke_wedge(
    start: ArrayLike,
    end: ArrayLike,
    width: float,
    height: float,
    perspective_matrix: ArrayLike,
    is_perspective: bool,
    view_matrix: ArrayLike,
    *,
    depth_point: ArrayLike | None = None,
    min_length: float = MIN_STROKE_PIXELS,
) -> StrokeWedge:
    """The blade plane and wedge of a stroke from pixel `start` to pixel `end`.

    The plane contains the view rays through both ends (so, in perspective,
    the eye; in ortho, the view direction). Its point is where the ray
    through `start` meets the view-aligned plane through `depth_point`
    (like mesh.bisect's "start point at the view's depth"; pass
    `region_3d.view_location`); by default the view matrix's origin, which
    in perspective is the eye. Raises StrokeTooShortError (a ValueError) when
    the ends are less than `min_length` pixels apart, so a modal can ignore
    the click.
    """
    start = _pixel(start, "start")
    end = _pixel(end, "end")
    delta = end - start
    length = float(np.hypot(*delta))
    if not length >= min_length:
        raise StrokeTooShortError(f"stroke is {length:.2f} px long; a blade needs at least {min_length} px")
    along = delta / length
    right = np.array([along[1], -along[0]])
    persmat = _matrix(perspective_matrix, "perspective_matrix")
    _check_region_size(width, height)
    plane_row = _pull_back_line(right, start, width, height, persmat)
    bounds = np.vstack(
        [
            _pull_back_line(along, start, width, height, persmat),
            _pull_back_line(-along, end, width, height, persmat),
            _unit_row(persmat[2] + persmat[3]),  # clip z >= -w: in front of the near plane
        ]
    )
    origin, direction = region_to_ray(start[0], start[1], width, height, persmat, is_perspective, view_matrix)
    if depth_point is None:
        depth = np.linalg.inv(_matrix(view_matrix, "view_matrix"))[:3, 3]
    else:
        depth = _vector3(depth_point, "depth_point")
    forward = bounds[2, :3]
    point = origin + direction * (forward @ (depth - origin)) / (forward @ direction)
    point -= (plane_row[:3] @ point + plane_row[3]) * plane_row[:3]  # drop rounding drift
    return StrokeWedge(StrokePlane(point, plane_row[:3].copy()), bounds)


def stroke_plane(*args: Any, **kwargs: Any) -> StrokePlane:
    """The blade plane of a stroke: `stroke_wedge(...).plane`, same arguments."""
    return stroke_wedge(*args, **kwargs).plane


def rotate_stroke(
    start: ArrayLike, end: ArrayLike, angle: float, pivot: ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Turn a stroke by `angle` radians counter-clockwise on screen (y up).

    Turns about `pivot` (e.g. the cursor), by default the stroke's midpoint;
    returns the new (start, end).
    """
    start = _pixel(start, "start")
    end = _pixel(end, "end")
    centre = (start + end) / 2.0 if pivot is None else _pixel(pivot, "pivot")
    cos, sin = np.cos(angle), np.sin(angle)
    rotation = np.array([[cos, -sin], [sin, cos]])
    return centre + rotation @ (start - centre), centre + rotation @ (end - centre)


def _pull_back_line(
    normal: np.ndarray, anchor: np.ndarray, width: float, height: float, persmat: np.ndarray
) -> np.ndarray:
    """World plane row of the screen line normal . (p - anchor) = 0 (module docstring)."""
    half = np.array([width, height], dtype=np.float64) / 2.0
    row = normal[0] * half[0] * persmat[0] + normal[1] * half[1] * persmat[1] + (normal @ (half - anchor)) * persmat[3]
    return _unit_row(row)


def _unit_row(row: np.ndarray) -> np.ndarray:
    scale = np.linalg.norm(row[:3])
    if not scale > 0.0 or not np.isfinite(scale):
        raise ValueError("perspective_matrix is degenerate: a screen line maps to no world plane")
    return row / scale


def _check_region_size(width: float, height: float) -> None:
    if not (width > 0 and height > 0):
        raise ValueError(f"region size must be positive, got {width} x {height}")


def _region_to_ndc(x: ArrayLike, y: ArrayLike, width: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    _check_region_size(width, height)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    return 2.0 * x / width - 1.0, 2.0 * y / height - 1.0


def _matrix(value: ArrayLike, name: str) -> np.ndarray:
    matrix = np.asarray(value, dtype=np.float64)
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise ValueError(f"{name} must be a finite 4x4 matrix, got shape {matrix.shape}")
    return matrix


def _inverted(matrix: np.ndarray, name: str) -> np.ndarray:
    try:
        return np.linalg.inv(matrix)
    except np.linalg.LinAlgError:
        raise ValueError(f"{name} is not invertible") from None


def _pixel(value: ArrayLike, name: str) -> np.ndarray:
    point = np.asarray(value, dtype=np.float64)
    if point.shape != (2,) or not np.all(np.isfinite(point)):
        raise ValueError(f"{name} must be a finite (x, y) pixel, got {value!r}")
    return point


def _vector3(value: ArrayLike, name: str) -> np.ndarray:
    vector = np.array(value, dtype=np.float64)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise ValueError(f"{name} must be a finite 3D vector, got {value!r}")
    return vector
