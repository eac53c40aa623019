"""Non-planar faces the plane would split inconsistently: found among the crossed faces, fanned before the cut.

A non-planar face has no one surface; the volume rule (`core/mesh/mass.py`) and Blender both take the fan of
triangles from its first corner. A straight chord through such a face follows that fan only when the plane
crosses the face twice and both crossings lie on one fan triangle; otherwise the face is replaced by its fan
first, and the triangles are cut. See docs/caps.md.
"""

from __future__ import annotations

from dataclasses import dataclass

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
    # Most crossed n-gons are flat (the caps of earlier cuts): the rest of the test is for the others.
    bent = _out_of_plane(mesh, corners, face_of, offsets) > flatness
    if not bent.all():
        faces = faces[bent]
        if not len(faces):
            return faces
        corners, face_of, offsets = corners_of_faces(mesh.face_offsets, faces)
    sizes = offsets[1:] - offsets[:-1]
    local = np.arange(len(corners)) - offsets[face_of]
    s = side[mesh.corner_verts[corners]]
    simple, prev_sign, next_sign = simple_faces(s, face_of, offsets, sizes)
    # Fan triangle t (1..n-2) joins corners 0, t and t+1: the range of triangles each point of the cut is on.
    n = sizes[face_of]
    s_next = s[next_corners(offsets)]
    crossing = s * s_next < 0  # the plane crosses the edge from this corner to the next
    turning = (s == 0) & (prev_sign * next_sign < 0)  # the cut passes through this corner
    first = np.where(
        crossing, np.minimum(np.maximum(local, 1), n - 2), np.where(local == 0, 1, np.maximum(local - 1, 1))
    )
    last = np.where(
        crossing, np.minimum(np.maximum(local, 1), n - 2), np.where(local == 0, n - 2, np.minimum(local, n - 2))
    )
    cut_point = crossing | turning
    lowest = np.maximum.reduceat(np.where(cut_point, first, 0), offsets[:-1])
    highest = np.minimum.reduceat(np.where(cut_point, last, n), offsets[:-1])
    along_fan = simple & (lowest <= highest)
    return faces[~along_fan]


def _out_of_plane(mesh: MeshData, corners: np.ndarray, face_of: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """How far each face's farthest corner lies from the plane through its first corner along its Newell normal."""
    p = mesh.positions.take(mesh.corner_verts[corners], axis=0).astype(np.float64)
    p -= p.take(offsets[:-1], axis=0).take(face_of, axis=0)  # around the first corner, for precision
    (x, y, z), (qx, qy, qz) = p.T, p.take(next_corners(offsets), axis=0).T
    count = len(offsets) - 1
    # Newell's normal, the sum of the corners' cross products, a component at a time (np.cross costs more)
    normal = np.stack(
        [
            np.bincount(face_of, y * qz - z * qy, count),
            np.bincount(face_of, z * qx - x * qz, count),
            np.bincount(face_of, x * qy - y * qx, count),
        ],
        axis=1,
    )
    length = np.sqrt((normal * normal).sum(axis=1))
    unit = np.divide(normal, length[:, None], out=np.zeros_like(normal), where=length[:, None] > 0)
    return np.maximum.reduceat(np.abs(np.einsum("ij,ij->i", p, unit.take(face_of, axis=0))), offsets[:-1])


@dataclass(frozen=True)
class Fans:
    """Faces replaced in place by their fans: face f's corners by the corners of its triangles (0, t, t+1)."""

    faces: np.ndarray  # the fanned faces, ascending
    counts: np.ndarray  # triangles in each fan
    corners: np.ndarray  # the fanned faces' corners
    corner_sources: np.ndarray  # source corner of each corner of the fans, three a triangle
    t: np.ndarray  # per triangle: its t, 1..n-2
    face_start: np.ndarray  # per triangle: its face's first corner
    face_size: np.ndarray  # per triangle: its face's corner count

    @classmethod
    def of(cls, face_offsets: np.ndarray, faces: np.ndarray) -> Fans:
        fo = face_offsets.astype(np.int64)
        sizes = fo[faces + 1] - fo[faces]
        counts = sizes - 2
        fan_of = np.repeat(np.arange(len(faces)), counts)
        t = np.arange(int(counts.sum())) - offsets_from_sizes(counts)[:-1][fan_of] + 1
        start = fo[faces][fan_of]
        sources = np.stack([start, start + t, start + t + 1], axis=1).reshape(-1)
        corners = corners_of_faces(fo, faces)[0]
        return cls(faces, counts, corners, sources, t, start, sizes[fan_of])

    @property
    def triangles(self) -> np.ndarray:
        """Where the fans' triangles are among the fanned mesh's faces."""
        first = self.faces + offsets_from_sizes(self.counts - 1)[:-1]
        return np.repeat(first, self.counts) + self.t - 1

    def face_values(self, values: np.ndarray, triangle_values: np.ndarray | None = None) -> np.ndarray:
        """Per-face `values` of the fanned mesh: each triangle its face's, or its own `triangle_values`."""
        if triangle_values is None:
            triangle_values = np.repeat(values[self.faces], self.counts, axis=0)
        at = np.repeat(self.faces - np.arange(len(self.faces)), self.counts)
        return np.insert(np.delete(values, self.faces, axis=0), at, triangle_values, axis=0)

    def corner_values(self, values: np.ndarray, fan_values: np.ndarray | None = None) -> np.ndarray:
        """Per-corner `values` of the fanned mesh: each fan corner its source corner's, or its own `fan_values`."""
        if fan_values is None:
            fan_values = values[self.corner_sources]
        removed_before = offsets_from_sizes(self.counts + 2)[:-1]
        at = np.repeat(self.face_start[self.t == 1] - removed_before, 3 * self.counts)
        return np.insert(np.delete(values, self.corners, axis=0), at, fan_values, axis=0)


def fanned(mesh: MeshData, fans: Fans) -> MeshData:
    """`mesh` with the `fans` faces replaced by their triangles: the corners keep their values, each triangle
    its face's, and each new diagonal gets default values (an edge that already joins its two corners is used
    instead)."""
    edges, fan_edges = _fan_edges(mesh, fans)
    attributes = {}
    for name, attr in mesh.attributes.items():
        if attr.domain == "EDGE":
            data = np.concatenate([attr.data, defaults(attr, len(edges) - mesh.num_edges)])
        elif attr.domain == "FACE":
            data = fans.face_values(attr.data)
        elif attr.domain == "CORNER":
            data = fans.corner_values(attr.data)
        else:
            data = attr.data
        attributes[name] = attr.with_data(data)
    sizes = fans.face_values(np.diff(mesh.face_offsets), np.full(len(fans.t), 3))
    return MeshData(
        mesh.positions,
        fans.corner_values(mesh.corner_verts),
        offsets_from_sizes(sizes),
        edges,
        fans.corner_values(mesh.corner_edges, fan_edges),
        attributes,
        trusted=True,
    )


def _fan_edges(mesh: MeshData, fans: Fans) -> tuple[np.ndarray, np.ndarray]:
    """The edges of the fanned mesh, and the edge of each corner of the fans: a triangle's edges from corner 0
    to t and from t+1 back to 0 are diagonals, except the fan's first and last, which are the face's own (as
    is t to t+1)."""
    fan_edges = mesh.corner_edges.astype(np.int64)[fans.corner_sources].reshape(-1, 3)
    t, size = fans.t, fans.face_size
    first = mesh.corner_verts[fans.face_start].astype(np.int64)
    # The diagonal from corner 0 to corner t (the triangle's first edge) or t+1 (its last).
    opening, closing = t > 1, t < size - 2
    a = np.concatenate([first[opening], first[closing]])
    b = mesh.corner_verts[
        np.concatenate([fans.face_start[opening] + t[opening], fans.face_start[closing] + t[closing] + 1])
    ]
    V, E = mesh.num_vertices, mesh.num_edges
    keys, inverse = np.unique(pair_keys(a, b, V), return_inverse=True)
    # Only edges at a fan's first corner can be a diagonal already.
    at_first = np.zeros(V, dtype=bool)
    at_first[first] = True
    nearby = (at_first[mesh.edges[:, 0]] | at_first[mesh.edges[:, 1]]).nonzero()[0]
    nearby_keys = pair_keys(mesh.edges[nearby, 0], mesh.edges[nearby, 1], V)
    order = np.argsort(nearby_keys)
    at = np.minimum(np.searchsorted(nearby_keys[order], keys), max(len(nearby) - 1, 0))
    found = nearby_keys[order][at] == keys if len(nearby) else np.zeros(len(keys), dtype=bool)
    ids = np.where(found, nearby[order][at] if len(nearby) else 0, E + np.cumsum(~found) - 1)[inverse.reshape(-1)]
    fan_edges[opening, 0] = ids[: int(opening.sum())]
    fan_edges[closing, 2] = ids[int(opening.sum()) :]
    made = keys[~found]
    edges = np.concatenate([mesh.edges, np.stack([made // V, made % V], axis=1).astype(mesh.edges.dtype)])
    return edges, fan_edges.reshape(-1).astype(np.int32)
