"""Convex hulls from Blender's `bmesh.ops.convex_hull`, for the core's hull-based logic (`core.mesh.convex`).

The core stays free of bpy, so it takes these functions as its `HullVolume` and
`HullPlanes`. Blender's hull is 25-60 times faster than a quickhull in numpy
(docs/collision.md).
"""

from __future__ import annotations

import bmesh
import bpy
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
    and (F,) offsets; none when the points are flat or fewer than four.

    The faces are read through a temporary mesh (`foreach_get`): reading them
    face by face from the bmesh cost more than the hull. Blender's hull makes
    triangles, so a face's first three corners give its plane.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 4:
        return np.zeros((0, 3)), np.zeros(0)
    bm = _hull(points)
    mesh = bpy.data.meshes.new("blade_slice hull")
    try:
        bm.to_mesh(mesh)
        faces = len(mesh.polygons)
        rough, starts, corners = np.empty(3 * faces), np.empty(faces, np.int32), np.empty(len(mesh.loops), np.int32)
        mesh.polygons.foreach_get("normal", rough)
        mesh.polygons.foreach_get("loop_start", starts)
        mesh.loops.foreach_get("vertex_index", corners)
    finally:
        bpy.data.meshes.remove(mesh)
        bm.free()
    # The mesh holds float32 positions: the planes come from the points themselves, oriented as the faces.
    a, b, c = (points[corners[starts + k]] for k in range(3))
    u, v = b - a, c - a
    normals = u[:, [1, 2, 0]] * v[:, [2, 0, 1]] - u[:, [2, 0, 1]] * v[:, [1, 2, 0]]  # np.cross costs 10x
    lengths = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    keep = lengths > 1e-12 * float(np.ptp(points, axis=0).max()) ** 2
    normals = normals[keep] / lengths[keep, None]
    normals *= np.sign(np.einsum("ij,ij->i", normals, rough.reshape(-1, 3)[keep]))[:, None]
    return normals, np.einsum("ij,ij->i", normals, a[keep])


def _hull(points: np.ndarray) -> bmesh.types.BMesh:
    """A bmesh of `points` (in order, so vertex i is point i) and the faces of their convex hull."""
    bm = bmesh.new()
    add = bm.verts.new
    for point in points.tolist():
        add(point)
    bm.verts.index_update()
    bmesh.ops.convex_hull(bm, input=bm.verts[:])
    return bm
