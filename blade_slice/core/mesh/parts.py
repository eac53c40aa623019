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
from .ragged import corners_of_faces, offsets_from_sizes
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
    if not mesh.num_vertices:
        return np.zeros(0, dtype=np.int64)
    parts = _EdgeParts.of(mesh, tolerance)
    if parts is None:
        return np.zeros(mesh.num_vertices, dtype=np.int64)
    return parts.roots[parts.welded[parts.vertex_part]]


@dataclass
class _EdgeParts:
    """A mesh's parts by its edges, and which of them share positions.

    `vertex_part` numbers the parts by edges 0.. in the order of their lowest vertex (`roots`); `welded` gives
    each the lowest part it shares a position with, directly or through others; `lo`, `hi` are their boxes.
    """

    vertex_part: np.ndarray
    roots: np.ndarray
    welded: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def of(cls, mesh: MeshData, tolerance: float) -> _EdgeParts | None:
        """The parts of a mesh with vertices, or None when it is one part by its edges (most halves)."""
        by_edges = connected_labels(mesh.num_vertices, mesh.edges[:, 0], mesh.edges[:, 1])
        if not by_edges.any():
            return None  # positions can only join more
        vertex_part, count = _numbered(by_edges)
        roots = np.flatnonzero(by_edges == np.arange(len(by_edges)))
        positions = mesh.positions
        lo, hi = _part_boxes(positions, vertex_part, count)
        size = float((hi.max(axis=0) - lo.min(axis=0)).max())
        near = _near_other_parts(positions, vertex_part, lo, hi, tolerance * size)
        welded = near[position_classes(positions[near], tolerance * size)]
        # Parts that share a position are joined as parts: a graph of a few nodes, not of every vertex.
        joined = connected_labels(count, vertex_part[near], vertex_part[welded])
        return cls(vertex_part, roots, joined, lo, hi)


# Above this many pairs of parts whose boxes overlap, or this many parts (their pairs are tested at once),
# every vertex is welded: the passes would cost more.
_MOST_OVERLAPS = 32
_MOST_PARTS = 256


def _near_other_parts(
    positions: np.ndarray, part: np.ndarray, lo: np.ndarray, hi: np.ndarray, tolerance: float
) -> np.ndarray:
    """The vertices within `tolerance` of the bounding box (`lo`, `hi` per part) of a part other than their own."""
    count = len(lo)
    if count > _MOST_PARTS:
        return np.arange(len(positions))
    lo, hi = lo - tolerance, hi + tolerance
    a, b = np.nonzero(np.triu((lo[:, None] <= hi[None, :]).all(axis=2) & (lo[None, :] <= hi[:, None]).all(axis=2), 1))
    if len(a) > _MOST_OVERLAPS:
        return np.arange(len(positions))
    near = np.zeros(len(positions), dtype=bool)
    for i, j in zip(a.tolist(), b.tolist()):  # a few pairs (shells in shells): one pass over the vertices each
        shared_lo, shared_hi = np.maximum(lo[i], lo[j]), np.minimum(hi[i], hi[j])
        inside = np.flatnonzero((part == i) | (part == j))
        for axis in range(3):  # axis by axis on the vertices still inside: `all(axis=1)` on rows is slow
            column = positions[inside, axis]
            inside = inside[(column >= shared_lo[axis]) & (column <= shared_hi[axis])]
        near[inside] = True
    return np.flatnonzero(near)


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
    edge_parts = _EdgeParts.of(mesh, tolerance)
    count = 1
    if edge_parts is not None:
        # Welding, joining and merging work on the parts by edges and their boxes: the vertices are renumbered
        # once, after all three.
        vertex_part = edge_parts.vertex_part
        face_edge_part = vertex_part[mesh.corner_verts[mesh.face_offsets[:-1]]]
        faces = np.bincount(face_edge_part, minlength=len(edge_parts.lo))
        target, count = _numbered(edge_parts.welded)
        lo, hi, faces = _merged_boxes(target, count, edge_parts.lo, edge_parts.hi, faces)
        if join_overlapping:
            joined, count = _numbered(_join_overlapping(lo, hi))
            lo, hi, faces = _merged_boxes(joined, count, lo, hi, faces)
            target = joined[target]
        merge, count = _numbered(_merge_slivers(lo, hi, faces, min_size))
        final = merge[target]  # per part by edges (most halves in parts end as one: nothing more to gather)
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
    vertex_part, face_part = final[vertex_part], final[face_edge_part]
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
    order, bounds = _runs(labels, count)
    local = np.empty(len(labels), dtype=np.int64)
    local[order] = np.arange(len(labels)) - bounds[labels[order]]
    return order, bounds, local


def _runs(labels: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Elements sorted by label (in 0..count - 1), and where each label's run starts, with the total at the end."""
    # A stable sort of 16-bit keys is a radix sort in numpy: one pass, where int64 keys need a merge sort.
    keys = labels.astype(np.uint16) if count <= 1 << 16 else labels
    return np.argsort(keys, kind="stable"), offsets_from_sizes(np.bincount(labels, minlength=count))


OVERLAP_TO_JOIN = 0.5  # of the smaller part's bounding box


def _part_boxes(positions: np.ndarray, vertex_part: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Each part's bounding box (float64; every part has a vertex): the vertices sorted by part once, then each
    axis reduced run by run (`ufunc.at` is several times slower)."""
    order, bounds = _runs(vertex_part, count)
    starts = bounds[:-1]
    columns = [positions[:, axis].take(order) for axis in range(3)]
    lo = np.stack([np.minimum.reduceat(column, starts) for column in columns], axis=1)
    hi = np.stack([np.maximum.reduceat(column, starts) for column in columns], axis=1)
    return lo.astype(np.float64), hi.astype(np.float64)


def _merged_boxes(
    target: np.ndarray, count: int, lo: np.ndarray, hi: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boxes and face counts of the parts that `target` (part -> new part in 0..count - 1) joins."""
    merged_lo = np.full((count, 3), np.inf)
    merged_hi = np.full((count, 3), -np.inf)
    np.minimum.at(merged_lo, target, lo)
    np.maximum.at(merged_hi, target, hi)
    return merged_lo, merged_hi, np.bincount(target, weights=faces, minlength=count)


def _join_overlapping(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """For each part (by its box), the lowest part it is joined to: boxes that overlap by `OVERLAP_TO_JOIN` of
    the smaller one are joined."""
    extent = hi - lo
    shared = np.minimum(hi[:, None], hi[None, :]) - np.maximum(lo[:, None], lo[None, :])  # (count, count, 3)
    # Per axis, the shared length over the shorter extent; an axis where a part is flat counts as shared
    # when the other part's extent holds it.
    shorter = np.minimum(extent[:, None], extent[None, :])
    fraction = np.where(shorter > 0, shared / np.where(shorter > 0, shorter, 1.0), (shared >= 0).astype(float))
    overlap = np.clip(fraction, 0.0, 1.0).prod(axis=2)
    a, b = np.nonzero(np.triu(overlap >= OVERLAP_TO_JOIN, k=1))
    return connected_labels(len(lo), a, b)


def _merge_slivers(lo: np.ndarray, hi: np.ndarray, faces: np.ndarray, min_size: float) -> np.ndarray:
    """For each part (by its box and face count), the part it becomes: a sliver becomes the part nearest to it."""
    count = len(lo)
    diagonal = np.linalg.norm(hi - lo, axis=1)
    sliver = (faces == 0) | (diagonal < min_size)
    keep = np.flatnonzero(~sliver)
    if not len(keep):
        return np.zeros(count, dtype=np.int64)
    small = np.flatnonzero(sliver)
    target = np.arange(count)
    if not len(small):
        return target
    # Distance between bounding boxes: the gap along each axis, zero where they overlap.
    gap = np.maximum(0.0, np.maximum(lo[small, None] - hi[None, keep], lo[None, keep] - hi[small, None]))
    distance = np.linalg.norm(gap, axis=2)
    target[small] = keep[np.lexsort((-diagonal[keep][None, :].repeat(len(small), 0), distance), axis=1)[:, 0]]
    return target


__all__ = ["Part", "part_labels", "split_parts"]
