"""One mesh per connected part: what falls apart after a cut becomes pieces of its own.

Parts are connected across seams by position, not only by vertex index, so a
mesh split at UV seams or hard edges stays one part. Every attribute is carried, and the cap
faces and cap edges a cut reported are renumbered into each part. Parts too
small to be pieces of their own are merged into their nearest neighbour (see
docs/parts.md).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .mesh_data import MeshData
from .ragged import corners_of_faces, offsets_from_sizes
from .welding import (
    SWEEP,
    Components,
    connected_components,
    connected_labels,
    position_classes,
    sweep_pairs,
)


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
        by_edges = connected_components(mesh.num_vertices, mesh.edges[:, 0], mesh.edges[:, 1])
        if by_edges.single:
            return None  # positions can only join more
        vertex_part = by_edges.per_node()
        columns = mesh.positions.T.copy()  # (3, V): each coordinate contiguous
        lo, hi = _part_boxes(columns, by_edges)
        size = float((hi.max(axis=0) - lo.min(axis=0)).max())
        return cls(vertex_part, by_edges.roots, _welded_parts(columns, vertex_part, lo, hi, tolerance * size), lo, hi)


# Above this many pairs of parts whose boxes overlap, or this many parts (their pairs are tested at once),
# every vertex is welded at once: the pairs' passes would cost more.
_MOST_OVERLAPS = 32
_MOST_PARTS = 256


def _welded_parts(
    columns: np.ndarray, part: np.ndarray, lo: np.ndarray, hi: np.ndarray, tolerance: float
) -> np.ndarray:
    """For each part (`part` per vertex, at `columns` (3, V); `lo`, `hi` its box), the lowest part it shares a
    position with (within `tolerance` in every coordinate), directly or through others.

    Only parts whose boxes come within `tolerance` can share one, and only at their vertices inside both boxes:
    those of one part are compared with the other's (Suzanne's eyes against the head around them).
    """
    count = len(lo)
    if count <= _MOST_PARTS:
        lo, hi = lo - tolerance, hi + tolerance
        near = np.triu((lo[:, None] <= hi[None, :]).all(axis=2) & (lo[None, :] <= hi[:, None]).all(axis=2), 1)
        a, b = np.nonzero(near)
        if len(a) <= _MOST_OVERLAPS:
            touching = [
                (i, j)
                for i, j in zip(a.tolist(), b.tolist())
                if _share_a_position(
                    columns, part, (i, j), (np.maximum(lo[i], lo[j]), np.minimum(hi[i], hi[j])), tolerance
                )
            ]
            return connected_labels(count, [i for i, _ in touching], [j for _, j in touching])
    welded = position_classes(columns.T, tolerance)
    return connected_labels(count, part, part[welded])


def _share_a_position(
    columns: np.ndarray,
    part: np.ndarray,
    pair: tuple[int, int],
    shared: tuple[np.ndarray, np.ndarray],
    tolerance: float,
) -> bool:
    """Whether a vertex of one part of `pair` and one of the other (at `columns` (3, V)) are within `tolerance` in
    every coordinate; only vertices inside the box `shared` (its low and high corners) can be."""
    (i, j), (shared_lo, shared_hi) = pair, shared
    inside = part == i
    inside |= part == j
    for column, low, high in zip(columns, shared_lo.tolist(), shared_hi.tolist()):
        inside &= column >= low
        inside &= column <= high
    inside = np.flatnonzero(inside)
    of_i = part[inside] == i
    if of_i.all() or not of_i.any():
        return False
    # Sorted along one oblique direction, each point is compared with those after it within reach (`sweep_pairs`:
    # a few, the tolerance being far below the spacing of a mesh's vertices); only pairs with one point of each
    # part count.
    along = SWEEP @ columns[:, inside].astype(np.float64)
    order = np.argsort(along)
    along, inside, of_i = along[order], inside[order], of_i[order]
    for active, lag in sweep_pairs(along, tolerance):
        pairs = active[of_i[active] != of_i[active + lag]]
        a, b = inside[pairs], inside[pairs + lag]
        # float64, as `position_classes` compares
        within = [np.abs(column[a].astype(np.float64) - column[b]) <= tolerance for column in columns]
        if functools.reduce(np.logical_and, within, np.ones(len(a), dtype=bool)).any():
            return True
    return False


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
        target, count = _numbered(edge_parts.welded)
        lo, hi = _merged_boxes(target, count, edge_parts.lo, edge_parts.hi)
        if join_overlapping:
            joined, count = _numbered(_join_overlapping(lo, hi))
            lo, hi = _merged_boxes(joined, count, lo, hi)
            target = joined[target]
    if count > 1:  # one part is one whether a sliver or not: its faces need no count (Suzanne's head and eyes)
        face_edge_part = vertex_part[mesh.corner_verts[mesh.face_offsets[:-1]]]
        faces = np.bincount(target[face_edge_part], minlength=count)
        merge, count = _numbered(_merge_slivers(lo, hi, faces, min_size))
        final = merge[target]  # per part by edges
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


def _part_boxes(columns: np.ndarray, parts: Components) -> tuple[np.ndarray, np.ndarray]:
    """Each part's bounding box (float64; `columns` (3, V) are the vertices' coordinates): the vertices of every
    part but the largest gathered part by part from their runs, the largest one's masked; no sort of the
    vertices, no reduction per run."""
    count, runs = len(parts.roots), parts.run_component
    largest = int(np.bincount(runs, weights=parts.run_sizes, minlength=count).argmax())
    others = np.flatnonzero(runs != largest)
    others = others[np.argsort(runs[others], kind="stable")]
    vertices, _, _ = corners_of_faces(parts.bounds, others)
    starts = offsets_from_sizes(np.bincount(runs[others], weights=parts.run_sizes[others], minlength=count))[:-1]
    rest = np.ones(columns.shape[1], dtype=bool)
    rest[vertices] = False
    lo, hi = np.empty((count, 3)), np.empty((count, 3))
    others_mask = np.arange(count) != largest
    for axis, column in enumerate(columns):
        picked = column.take(vertices)
        lo[others_mask, axis] = np.minimum.reduceat(picked, starts[others_mask])
        hi[others_mask, axis] = np.maximum.reduceat(picked, starts[others_mask])
        kept = column[rest]
        lo[largest, axis], hi[largest, axis] = kept.min(), kept.max()
    return lo, hi


def _merged_boxes(target: np.ndarray, count: int, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boxes of the parts that `target` (part -> new part in 0..count - 1) joins."""
    merged_lo = np.full((count, 3), np.inf)
    merged_hi = np.full((count, 3), -np.inf)
    np.minimum.at(merged_lo, target, lo)
    np.maximum.at(merged_hi, target, hi)
    return merged_lo, merged_hi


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
