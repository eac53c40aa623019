"""Convex hulls from Blender's `bmesh.ops.convex_hull`, for the core's hull-based logic (`core.mesh.convex`).

The core stays free of bpy, so it takes these functions as its `HullVolume` and
`HullTriangles`. Blender's hull is 25-60 times faster than a quickhull in numpy
(docs/collision.md).
"""

from __future__ import annotations

import bmesh
import bpy
import numpy as np

from ..mesh.face_offsets import read_face_offsets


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

    The faces are read through a temporary mesh (`foreach_get`): reading them
    face by face from the bmesh cost more than the hull. Blender's hull makes
    triangles, so a face's first three corners are it.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 4:
        return np.zeros((0, 3), np.intp)
    bm = _hull(points)
    mesh = bpy.data.meshes.new("blade_slice hull")
    try:
        bm.to_mesh(mesh)
        starts, corners = read_face_offsets(mesh)[:-1], np.empty(len(mesh.loops), np.int32)
        mesh.loops.foreach_get("vertex_index", corners)
    finally:
        bpy.data.meshes.remove(mesh)
        bm.free()
    return np.stack([corners[starts + k] for k in range(3)], axis=1)


def _hull(points: np.ndarray) -> bmesh.types.BMesh:
    """A bmesh of `points` (in order, so vertex i is point i) and the faces of their convex hull."""
    bm = bmesh.new()
    add = bm.verts.new
    for point in points.tolist():
        add(point)
    bm.verts.index_update()
    bmesh.ops.convex_hull(bm, input=bm.verts[:])
    return bm
