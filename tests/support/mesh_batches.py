"""Hit-test inputs built from plain arrays: axis-aligned boxes in `bound_box` order, and many meshes in one batch."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from blade_slice.core.view.hit_test import MeshBatch, _checked_mesh

# Blender's `Object.bound_box` corner order: which of x, y, z is at its max
# in each corner (---, --+, -++, -+-, +--, +-+, +++, ++-).
_BOUND_BOX_AT_MAX = np.array(
    [[0, 0, 0], [0, 0, 1], [0, 1, 1], [0, 1, 0], [1, 0, 0], [1, 0, 1], [1, 1, 1], [1, 1, 0]],
    dtype=bool,
)


def aabb_corners(mins: ArrayLike, maxs: ArrayLike) -> np.ndarray:
    """(N, 8, 3) corners of axis-aligned boxes (N, 3) in `bound_box` order."""
    mins = np.asarray(mins, dtype=np.float64)
    maxs = np.asarray(maxs, dtype=np.float64)
    if mins.ndim != 2 or mins.shape[1:] != (3,) or maxs.shape != mins.shape:
        raise ValueError(f"box mins and maxs must both be (N, 3), got {mins.shape} and {maxs.shape}")
    if np.any(maxs < mins):
        raise ValueError("box maxs must not be below mins")
    return np.where(_BOUND_BOX_AT_MAX[None], maxs[:, None, :], mins[:, None, :])


def pack_meshes(meshes: Iterable[Sequence[ArrayLike]]) -> MeshBatch:
    """One `MeshBatch` from (world positions (V, 3), corner_verts (L,), face_offsets (F + 1,)) per mesh."""
    positions, corner_verts, face_offsets = [], [], []
    vertex_base = corner_base = 0
    for mesh_positions, mesh_corner_verts, mesh_face_offsets in meshes:
        mesh_positions, mesh_corner_verts, mesh_face_offsets = _checked_mesh(
            mesh_positions, mesh_corner_verts, mesh_face_offsets
        )
        positions.append(mesh_positions)
        corner_verts.append(mesh_corner_verts + vertex_base)
        face_offsets.append(mesh_face_offsets[:-1] + corner_base)
        vertex_base += len(mesh_positions)
        corner_base += len(mesh_corner_verts)
    count = len(positions)
    if count == 0:
        empty = np.zeros(0, dtype=np.int64)
        return MeshBatch(np.zeros((0, 3)), empty, np.zeros(1, dtype=np.int64), empty, empty, 0)
    owners = np.arange(count)
    return MeshBatch(
        positions=np.concatenate(positions),
        corner_verts=np.concatenate(corner_verts),
        face_offsets=np.append(np.concatenate(face_offsets), corner_base),
        vertex_owner=np.repeat(owners, [len(p) for p in positions]),
        face_owner=np.repeat(owners, [len(f) for f in face_offsets]),
        count=count,
    )
