"""Convex hulls from Blender's `bmesh.ops.convex_hull`, for the core's hull-based logic (`core.mesh.convex`).

The core stays free of bpy, so it takes these functions as its `HullVolume` and
`HullTriangles`. Blender's hull is 25-60 times faster than a quickhull in numpy
(docs/collision.md).
"""

from __future__ import annotations

from itertools import chain
from operator import attrgetter

import bmesh
import numpy as np

_index, _verts = attrgetter("index"), attrgetter("verts")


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


def hull_triangles(points: np.ndarray) -> np.ndarray:
    """The triangles of the convex hull of (N, 3) `points`: (F, 3) indices into them; none when the points are
    flat or fewer than four.

    Read from the bmesh's faces in one pass (Blender's hull makes triangles): a temporary mesh datablock to
    `foreach_get` from costs its creation and removal, which grow with the file's datablocks (docs/collision.md).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 4:
        return np.zeros((0, 3), np.intp)
    bm = _hull(points)
    try:
        corners = np.fromiter(map(_index, chain.from_iterable(map(_verts, bm.faces))), np.intp)
        faces = len(bm.faces)
    finally:
        bm.free()
    if len(corners) != 3 * faces:  # one n-gon would shift every later triangle's corners
        raise RuntimeError(f"Blender's convex hull of {len(points)} points made faces that are not all triangles")
    return corners.reshape(-1, 3)


def _hull(points: np.ndarray) -> bmesh.types.BMesh:
    """A bmesh of `points` (in order, so vertex i is point i) and the faces of their convex hull."""
    bm = bmesh.new()
    add = bm.verts.new
    for point in points.tolist():
        add(point)
    bm.verts.index_update()
    bmesh.ops.convex_hull(bm, input=bm.verts[:])
    return bm
