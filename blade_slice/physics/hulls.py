"""Convex hull volumes from Blender's `bmesh.ops.convex_hull`, for the core's hull-based logic (`core.mesh.convex`).

The core stays free of bpy, so it takes this function as its `HullVolume`.
Blender's hull is 25-60 times faster than a quickhull in numpy (docs/collision.md).
"""

from __future__ import annotations

import bmesh
import numpy as np


def hull_volume(points: np.ndarray) -> float:
    """The volume of the convex hull of (N, 3) `points`; 0 when they are flat or fewer than four."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 4:
        return 0.0
    bm = bmesh.new()
    try:
        add = bm.verts.new
        for point in points.tolist():
            add(point)
        bmesh.ops.convex_hull(bm, input=bm.verts[:])
        return abs(bm.calc_volume())
    finally:
        bm.free()
