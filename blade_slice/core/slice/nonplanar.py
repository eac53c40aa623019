"""Non-planar faces the plane would split inconsistently: found among the crossed faces, fanned before the cut.

A non-planar face has no one surface; the volume rule (`core/mesh/mass.py`) and Blender both take the fan of
triangles from its first corner. A straight chord through such a face follows that fan only when the plane
crosses the face twice and both crossings lie on one fan triangle; otherwise the face is replaced by its fan
first, and the triangles are cut. See docs/caps.md.
"""

from __future__ import annotations

import numpy as np

from ..mesh.mesh_data import MeshData
from ..mesh.ragged import corners_of_faces, next_corners, offsets_from_sizes, pair_keys
from .attribute_transfer import defaults
from .face_split import simple_faces


def faces_to_fan(mesh: MeshData, side: np.ndarray, faces: np.ndarray, flatness: float) -> np.ndarray:
    """Of the crossed `faces`, those of 4 or more corners whose corners lie farther than `flatness` from their
    plane and that a straight chord would not split along their fan: more than two crossings, or two that lie
    on different fan triangles."""
    faces = faces[(mesh.face_offsets[faces + 1] - mesh.face_offsets[faces]) >= 4]
    if not len(faces):
        return faces
    corners, face_of, offsets = corners_of_faces(mesh.face_offsets, faces)
    sizes = np.diff(offsets)
    local = np.arange(len(corners)) - offsets[face_of]
    s = side[mesh.corner_verts[corners]]
    simple, prev_sign, next_sign = simple_faces(s, face_of, offsets, sizes)
    # Fan triangle t (1..n-2) joins corners 0, t and t+1: the range of triangles each point of the cut is on.
    n = sizes[face_of]
    s_next = s[next_corners(offsets)]
    crossing = s * s_next < 0  # the plane crosses the edge from this corner to the next
    turning = (s == 0) & (prev_sign * next_sign < 0)  # the cut passes through this corner
    first = np.where(crossing, np.clip(local, 1, n - 2), np.where(local == 0, 1, np.maximum(local - 1, 1)))
    last = np.where(crossing, np.clip(local, 1, n - 2), np.where(local == 0, n - 2, np.minimum(local, n - 2)))
    cut_point = crossing | turning
    lowest = np.maximum.reduceat(np.where(cut_point, first, 0), offsets[:-1])
    highest = np.minimum.reduceat(np.where(cut_point, last, n), offsets[:-1])
    along_fan = simple & (lowest <= highest)
    return faces[~along_fan & (_out_of_plane(mesh, corners, face_of, offsets) > flatness)]


def _out_of_plane(mesh: MeshData, corners: np.ndarray, face_of: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """How far each face's farthest corner lies from the plane through its first corner along its Newell normal."""
    p = mesh.positions[mesh.corner_verts[corners]].astype(np.float64)
    p -= p[offsets[:-1]][face_of]  # around the first corner, for precision
    crossed = np.cross(p, p[next_corners(offsets)])
    normal = np.stack([np.bincount(face_of, crossed[:, k], len(offsets) - 1) for k in range(3)], axis=1)
    length = np.linalg.norm(normal, axis=1)
    unit = np.divide(normal, length[:, None], out=np.zeros_like(normal), where=length[:, None] > 0)
    return np.maximum.reduceat(np.abs(np.einsum("ij,ij->i", p, unit[face_of])), offsets[:-1])


def fanned(mesh: MeshData, faces: np.ndarray) -> MeshData:
    """`mesh` with each of `faces` replaced, in place, by the triangles (0, t, t+1) of its fan from its first
    corner: the corners keep their values, each triangle its face's, and each new diagonal gets default values
    (an edge that already joins its two vertices is used instead)."""
    fo = mesh.face_offsets.astype(np.int64)
    sizes = np.diff(fo)
    count = np.ones(mesh.num_faces, dtype=np.int64)
    count[faces] = sizes[faces] - 2
    source_face = np.repeat(np.arange(mesh.num_faces), count)
    fan = np.zeros(mesh.num_faces, dtype=bool)
    fan[faces] = True
    new_sizes = np.where(fan[source_face], 3, sizes[source_face])
    new_offsets = offsets_from_sizes(new_sizes)
    new_face_of = np.repeat(np.arange(len(source_face)), new_sizes)
    local = np.arange(int(new_offsets[-1])) - new_offsets[:-1][new_face_of]
    f = source_face[new_face_of]
    # Triangle t of a fan: its rank among its face's triangles, plus one.
    t = new_face_of - offsets_from_sizes(count)[:-1][f] + 1
    in_fan = fan[f]
    source_corner = fo[f] + np.where(in_fan, np.where(local == 0, 0, t + local - 1), local)

    edges, corner_edges = _fan_edges(mesh, source_corner, in_fan, local, t, sizes[f], fo[f])
    attributes = {}
    for name, attr in mesh.attributes.items():
        if attr.domain == "EDGE":
            data = np.concatenate([attr.data, defaults(attr, len(edges) - mesh.num_edges)])
        elif attr.domain == "FACE":
            data = attr.data[source_face]
        elif attr.domain == "CORNER":
            data = attr.data[source_corner]
        else:
            data = attr.data
        attributes[name] = attr.with_data(data)
    return MeshData(
        mesh.positions,
        mesh.corner_verts[source_corner],
        new_offsets,
        edges,
        corner_edges,
        attributes,
        trusted=True,
    )


def _fan_edges(mesh: MeshData, source_corner, in_fan, local, t, size, face_start) -> tuple[np.ndarray, np.ndarray]:
    """The edges of the fanned mesh and each corner's edge: a triangle's edges from corner 0 to t and from
    t+1 back to 0 are diagonals, except the fan's first and last, which are the face's own (as is t to t+1)."""
    corner_edges = mesh.corner_edges.astype(np.int64)[source_corner]
    diagonal_at = in_fan & (((local == 0) & (t > 1)) | ((local == 2) & (t < size - 2)))
    # The diagonal from corner 0 to corner t (local 0) or t+1 (local 2).
    far = face_start[diagonal_at] + np.where(local[diagonal_at] == 0, t[diagonal_at], t[diagonal_at] + 1)
    a = mesh.corner_verts[face_start[diagonal_at]].astype(np.int64)
    b = mesh.corner_verts[far].astype(np.int64)
    V, E = mesh.num_vertices, mesh.num_edges
    keys = pair_keys(a, b, V)
    new_keys, inverse = np.unique(keys, return_inverse=True)
    existing_keys = pair_keys(mesh.edges[:, 0], mesh.edges[:, 1], V)
    order = np.argsort(existing_keys)
    at = np.minimum(np.searchsorted(existing_keys[order], new_keys), max(E - 1, 0))
    found = existing_keys[order][at] == new_keys if E else np.zeros(len(new_keys), dtype=bool)
    ids = np.where(found, order[at], E + np.cumsum(~found) - 1)
    corner_edges[diagonal_at] = ids[inverse.reshape(-1)]
    made = new_keys[~found]
    edges = np.concatenate([mesh.edges, np.stack([made // V, made % V], axis=1).astype(mesh.edges.dtype)])
    return edges, corner_edges.astype(np.int32)
