"""Convex hulls from Blender's `bmesh.ops.convex_hull`, for the core's hull-based logic (`core.mesh.convex`).

The core stays free of bpy, so it takes these functions as its `HullVolume` and
`HullPlanes`. Blender's hull is 25-60 times faster than a quickhull in numpy
(docs/collision.md).
"""

from __future__ import annotations

import bmesh
import numpy as np


def hull_volume(points: np.ndarray) -> float:
    """The volume of the convex hull of (N, 3) `points`; 0 when they are flat or fewer than four."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 4:
        return 0.0
    bm = _hull(points)
    try:
        return abs(bm.calc_volume())
    finally:
        bm.free()


def hull_planes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The faces of the convex hull of (N, 3) `points` as planes n . x <= offset: (F, 3) outward unit normals
    and (F,) offsets; none when the points are flat or fewer than four."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 4:
        return np.zeros((0, 3)), np.zeros(0)
    bm = _hull(points)
    try:
        corners = np.array([[v.index for v in face.verts[:3]] for face in bm.faces], dtype=np.int64)
    finally:
        bm.free()
    if not len(corners):
        return np.zeros((0, 3)), np.zeros(0)
    a, b, c = (points[corners[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    lengths = np.linalg.norm(normals, axis=1)
    keep = lengths > 1e-12 * float(np.ptp(points, axis=0).max()) ** 2
    normals, a = normals[keep] / lengths[keep, None], a[keep]
    normals *= np.where(np.einsum("ij,ij->i", normals, a - points.mean(axis=0)) < 0.0, -1.0, 1.0)[:, None]
    return normals, np.einsum("ij,ij->i", normals, a)


def _hull(points: np.ndarray) -> bmesh.types.BMesh:
    """A bmesh of `points` (in order, so vertex i is point i) and the faces of their convex hull."""
    bm = bmesh.new()
    add = bm.verts.new
    for point in points.tolist():
        add(point)
    bm.verts.index_update()
    bmesh.ops.convex_hull(bm, input=bm.verts[:])
    return bm
