"""One mesh per connected part: what falls apart after a cut becomes pieces of its own.

Parts are connected across seams by position, not only by vertex index, so a
mesh split at UV seams or hard edges stays one part. Every attribute is carried, and the cap
faces and cap edges a cut reported are renumbered into each part. Parts too
small to be pieces of their own are merged into their nearest neighbour (see
docs/parts.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .mesh_data import MeshData
from .ragged import corners_of_faces
from .welding import connected_labels, position_classes


@dataclass
class Part:
    """One connected part of a mesh, with the input's cap faces and cap edges as indices into it."""

    mesh: MeshData
    cap_faces: np.ndarray
    cap_edges: np.ndarray
    source_faces: np.ndarray  # the input face each face of the part is
    source_vertices: np.ndarray  # the input vertex each vertex of the part is


def part_labels(mesh: MeshData, tolerance: float = 1e-6) -> np.ndarray:
    """For each vertex, the lowest vertex of its part: vertices are connected by edges, and by sharing a
    position within `tolerance` times the mesh's size.

    Every vertex takes part, not only those on open edges: a split mesh and its welded copy (where shells
    that touch at a vertex share it) must give the same parts.
    """
    count = mesh.num_vertices
    if not count:
        return np.zeros(0, dtype=np.int64)
    by_edges = connected_labels(count, mesh.edges[:, 0], mesh.edges[:, 1])
    if not by_edges.any():
        return by_edges  # one part by its edges already (most halves): positions can only join more
    size = float(np.ptp(mesh.positions, axis=0).max())
    welded = position_classes(mesh.positions, tolerance * size)
    vertices = np.arange(count)
    return connected_labels(count, np.concatenate([vertices, vertices]), np.concatenate([by_edges, welded]))


def split_parts(
    mesh: MeshData,
    cap_faces: ArrayLike = (),
    cap_edges: ArrayLike = (),
    *,
    tolerance: float = 1e-6,
    min_size: float = 0.0,
    join_overlapping: bool = False,
) -> list[Part]:
    """The connected parts of `mesh`, in the order of their lowest vertex (none for an empty mesh).

    A part is a sliver when it has no faces (loose vertices and edges) or its
    bounding box's diagonal is below `min_size`; each sliver is merged into the
    part whose bounding box is nearest to its own (the larger on a tie). When
    every part is a sliver, they all stay one part. With `join_overlapping`,
    parts whose bounding boxes overlap by at least half of the smaller one stay
    together (shells inside shells, as Suzanne's eyes in her head: as bodies of
    their own they would start inside one another).
    """
    if not np.isfinite(min_size) or min_size < 0:
        raise ValueError(f"min_size must be a non-negative number, got {min_size!r}")
    if not mesh.num_vertices:
        return []
    cap_face_mask = _mask(mesh.num_faces, cap_faces, "cap face")
    cap_edge_mask = _mask(mesh.num_edges, cap_edges, "cap edge")
    vertex_part, count = _numbered(part_labels(mesh, tolerance))
    face_part = vertex_part[mesh.corner_verts[mesh.face_offsets[:-1]]]
    if count > 1 and join_overlapping:
        vertex_part, count = _numbered(_join_overlapping(mesh, vertex_part, count))
        face_part = vertex_part[mesh.corner_verts[mesh.face_offsets[:-1]]]
    if count > 1:
        vertex_part = _merge_slivers(mesh, vertex_part, face_part, count, min_size)
        vertex_part, count = _numbered(vertex_part)
        face_part = vertex_part[mesh.corner_verts[mesh.face_offsets[:-1]]]
    if count <= 1:
        return [
            Part(
                mesh,
                np.flatnonzero(cap_face_mask),
                np.flatnonzero(cap_edge_mask),
                np.arange(mesh.num_faces),
                np.arange(mesh.num_vertices),
            )
        ]
    edge_part = vertex_part[mesh.edges[:, 0]]

    # Sort every domain by part once; each part is then one slice of each array.
    vertex_order, vertex_bounds, vertex_local = _grouped(vertex_part, count)
    edge_order, edge_bounds, edge_local = _grouped(edge_part, count)
    face_order, face_bounds, _ = _grouped(face_part, count)
    corners, _, corner_offsets = corners_of_faces(mesh.face_offsets, face_order)
    corner_bounds = corner_offsets[face_bounds]
    corner_verts = vertex_local[mesh.corner_verts[corners]]
    corner_edges = edge_local[mesh.corner_edges[corners]]
    edges = vertex_local[mesh.edges[edge_order]]
    positions = mesh.positions[vertex_order]
    orders = {"POINT": vertex_order, "EDGE": edge_order, "FACE": face_order, "CORNER": corners}
    bounds = {"POINT": vertex_bounds, "EDGE": edge_bounds, "FACE": face_bounds, "CORNER": corner_bounds}
    attributes = {name: (attr, attr.data[orders[attr.domain]]) for name, attr in mesh.attributes.items()}
    sorted_cap_faces, sorted_cap_edges = cap_face_mask[face_order], cap_edge_mask[edge_order]

    parts = []
    for p in range(count):
        v0, v1 = vertex_bounds[p], vertex_bounds[p + 1]
        e0, e1 = edge_bounds[p], edge_bounds[p + 1]
        f0, f1 = face_bounds[p], face_bounds[p + 1]
        c0, c1 = corner_bounds[p], corner_bounds[p + 1]
        # trusted: slices of a checked mesh, renumbered part by part, need no second check
        part = MeshData(
            positions[v0:v1],
            corner_verts[c0:c1],
            corner_offsets[f0 : f1 + 1] - c0,
            edges[e0:e1],
            corner_edges[c0:c1],
            trusted=True,
        )
        for name, (attr, data) in attributes.items():
            lo, hi = bounds[attr.domain][p], bounds[attr.domain][p + 1]
            part.attributes[name] = attr.with_data(data[lo:hi])
        parts.append(
            Part(
                part,
                np.flatnonzero(sorted_cap_faces[f0:f1]),
                np.flatnonzero(sorted_cap_edges[e0:e1]),
                face_order[f0:f1],
                vertex_order[v0:v1],
            )
        )
    return parts


def _numbered(labels: np.ndarray) -> tuple[np.ndarray, int]:
    """Labels (each in 0..len - 1) renumbered 0.. in their order, and how many there are; no sort needed."""
    roots = np.zeros(len(labels), dtype=bool)
    roots[labels] = True
    rank = np.cumsum(roots) - 1
    return rank[labels], int(rank[-1]) + 1


def _mask(count: int, indices: ArrayLike, what: str) -> np.ndarray:
    indices = np.asarray(indices, dtype=np.int64).reshape(-1)
    if len(indices) and (indices.min() < 0 or indices.max() >= count):
        raise ValueError(f"a {what} index is outside 0..{count - 1}")
    mask = np.zeros(count, dtype=bool)
    mask[indices] = True
    return mask


def _grouped(labels: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elements sorted by label, where each label's run starts, and each element's index within its run."""
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(count + 1))
    local = np.empty(len(labels), dtype=np.int64)
    local[order] = np.arange(len(labels)) - bounds[labels[order]]
    return order, bounds, local


OVERLAP_TO_JOIN = 0.5  # of the smaller part's bounding box


def _part_boxes(positions: np.ndarray, vertex_part: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full((count, 3), np.inf)
    hi = np.full((count, 3), -np.inf)
    np.minimum.at(lo, vertex_part, positions)
    np.maximum.at(hi, vertex_part, positions)
    return lo, hi


def _join_overlapping(mesh: MeshData, vertex_part: np.ndarray, count: int) -> np.ndarray:
    """`vertex_part` with parts whose bounding boxes overlap by `OVERLAP_TO_JOIN` of the smaller one joined."""
    lo, hi = _part_boxes(mesh.positions.astype(np.float64), vertex_part, count)
    extent = hi - lo
    shared = np.minimum(hi[:, None], hi[None, :]) - np.maximum(lo[:, None], lo[None, :])  # (count, count, 3)
    # Per axis, the shared length over the shorter extent; an axis where a part is flat counts as shared
    # when the other part's extent holds it.
    shorter = np.minimum(extent[:, None], extent[None, :])
    fraction = np.where(shorter > 0, shared / np.where(shorter > 0, shorter, 1.0), (shared >= 0).astype(float))
    overlap = np.clip(fraction, 0.0, 1.0).prod(axis=2)
    a, b = np.nonzero(np.triu(overlap >= OVERLAP_TO_JOIN, k=1))
    return connected_labels(count, a, b)[vertex_part]


def _merge_slivers(
    mesh: MeshData, vertex_part: np.ndarray, face_part: np.ndarray, count: int, min_size: float
) -> np.ndarray:
    """`vertex_part` with every sliver's vertices given to the part nearest to it."""
    lo, hi = _part_boxes(mesh.positions.astype(np.float64), vertex_part, count)
    diagonal = np.linalg.norm(hi - lo, axis=1)
    has_faces = np.bincount(face_part, minlength=count) > 0
    sliver = ~has_faces | (diagonal < min_size)
    keep = np.flatnonzero(~sliver)
    if not len(keep):
        return np.zeros_like(vertex_part)
    small = np.flatnonzero(sliver)
    if not len(small):
        return vertex_part
    # Distance between bounding boxes: the gap along each axis, zero where they overlap.
    gap = np.maximum(0.0, np.maximum(lo[small, None] - hi[None, keep], lo[None, keep] - hi[small, None]))
    distance = np.linalg.norm(gap, axis=2)
    nearest = keep[np.lexsort((-diagonal[keep][None, :].repeat(len(small), 0), distance), axis=1)[:, 0]]
    target = np.arange(count)
    target[small] = nearest
    return target[vertex_part]


__all__ = ["Part", "part_labels", "split_parts"]
