"""Measures of Blender objects the tests take of pieces: world volume, world positions, closedness.

Needs bpy (imported by tests/blender only)."""

from __future__ import annotations

import bmesh
import numpy as np

from blade_slice.core.mesh.mass import mass_properties
from blade_slice.core.mesh.transforms import transform_points
from blade_slice.mesh import mesh_io


def world_volume(obj) -> float:
    data, _ = mesh_io.read_mesh(obj)
    return mass_properties(data).volume * abs(float(np.linalg.det(np.array(obj.matrix_world)[:3, :3])))


def world_positions(obj) -> np.ndarray:
    data, _ = mesh_io.read_mesh(obj)
    return transform_points(np.array(obj.matrix_world), data.positions)


def is_closed(mesh) -> bool:
    """Every edge joins exactly two faces wound the same way (bmesh's own judgement), and there are faces."""
    bm = bmesh.new()
    try:
        bm.from_mesh(mesh)
        return len(bm.faces) > 0 and all(edge.is_manifold and edge.is_contiguous for edge in bm.edges)
    finally:
        bm.free()
