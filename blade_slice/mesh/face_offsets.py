"""A mesh's face offsets (`polygons.loop_start` followed by the corner count), read and written as one array.

`loop_start` has an RNA getter and setter, so `foreach_get`/`foreach_set` call them face by face: 8 ms to
write 130k faces, about two thirds of writing a half. Each `MeshPolygon`'s pointer is the address of its entry
in the mesh's own offsets array (`rna_Mesh_polygons_lookup_int` takes it from `face_offsets_for_write()`, which
unshares the array, and the setter writes there), so the whole array is copied at that address instead. Where
the faces' pointers do not lay out one int32 array ending in the corner count, the RNA path serves. See
docs/mesh-io.md.
"""

from __future__ import annotations

import ctypes

import bpy
import numpy as np


def read_face_offsets(mesh: bpy.types.Mesh) -> np.ndarray:
    """The mesh's (faces + 1,) int32 face offsets."""
    faces, corners = len(mesh.polygons), len(mesh.loops)
    if corners == 3 * faces:  # only triangles (every face has three corners or more): nothing to read
        return np.arange(0, corners + 1, 3, dtype=np.int32)
    stored = _stored_offsets(mesh)
    if stored is not None:
        return stored.copy()
    offsets = np.empty(faces + 1, np.int32)
    mesh.polygons.foreach_get("loop_start", offsets[:-1])
    offsets[-1] = corners
    return offsets


def write_face_offsets(mesh: bpy.types.Mesh, offsets: np.ndarray) -> None:
    """Set the face offsets of a mesh whose faces and corners were added: `offsets` has faces + 1 entries, the
    last the corner count."""
    starts = np.ascontiguousarray(offsets[:-1], np.int32)
    stored = _stored_offsets(mesh)
    if stored is not None:
        stored[:-1] = starts
    else:
        mesh.polygons.foreach_set("loop_start", starts)


def _stored_offsets(mesh: bpy.types.Mesh) -> np.ndarray | None:
    """The mesh's offsets array itself (a view, valid until the mesh changes), or None where it is not where
    and what it should be."""
    polygons = mesh.polygons
    faces = len(polygons)
    if faces == 0:
        return None
    first = polygons[0].as_pointer()
    if polygons[faces - 1].as_pointer() - first != 4 * (faces - 1):
        return None
    stored = np.ctypeslib.as_array((ctypes.c_int32 * (faces + 1)).from_address(first))
    # The entry after the last face is the corner count in every mesh Blender keeps.
    return stored if stored[faces] == len(mesh.loops) else None
