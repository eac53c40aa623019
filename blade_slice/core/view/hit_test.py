"""Which objects a blade stroke cuts.

An object is hit when the stroke plane splits its vertices (some strictly on
each side) and the plane's cut through its surface reaches into the stroke
wedge (`view_plane.StrokeWedge`: the part of the plane between the view rays
through the stroke's ends, in front of the near clip plane). Objects that the
plane crosses beyond the stroke's ends, or behind the eye, are not hit.

The test, the same for bounding boxes and meshes: every face that the plane
crosses cuts it along a segment between two crossing points of its edges.
The segment is clipped against the wedge's three bounds (Liang-Barsky); the
object is hit if any clipped segment is non-empty. Bounds and plane are affine
functions, so their values at a crossing point interpolate the values at the
edge's ends and nothing is projected. This is exact for convex faces, so a
stroke drawn entirely inside a big low-poly object's outline still hits it,
while a stroke through a ring's hole does not; a concave face counts as its
convex hull. Looking at the surface alone is enough: the wedge is unbounded,
so if it meets the section of a closed mesh it also meets its boundary.

Two steps, both vectorized over all objects at once: `candidate_mask` runs
the test on world bounding boxes (a superset of the hits, since a mesh's
section lies inside its box's), `confirm_hits`/`confirm_hit` on the meshes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..mesh.ragged import next_corners
from .view_plane import StrokeWedge

# The faces of a box whose corners are in Blender's `Object.bound_box` order
# (---, --+, -++, -+-, +--, +-+, +++, ++- in x, y, z).
_BOX_FACES = np.array(
    [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [3, 2, 6, 7], [0, 3, 7, 4], [1, 2, 6, 5]],
    dtype=np.int64,
)


@dataclass(frozen=True)
class MeshBatch:
    """Several meshes in one set of arrays, for hit testing them together.

    `positions` (V, 3) world space, `corner_verts` (L,) indexing the batch's
    positions, `face_offsets` (F + 1,), and which mesh each vertex and face
    belongs to (`vertex_owner` (V,), `face_owner` (F,)).
    """

    positions: np.ndarray
    corner_verts: np.ndarray
    face_offsets: np.ndarray
    vertex_owner: np.ndarray
    face_owner: np.ndarray
    count: int


def world_bound_boxes(local_corners: ArrayLike, matrices: ArrayLike) -> np.ndarray:
    """(N, 8, 3) world corners from local `bound_box` corners (N, 8, 3) and `matrix_world`s (N, 4, 4)."""
    corners = np.asarray(local_corners, dtype=np.float64)
    matrices = np.asarray(matrices, dtype=np.float64)
    if corners.ndim != 3 or corners.shape[1:] != (8, 3):
        raise ValueError(f"local corners must be (N, 8, 3), got {corners.shape}")
    if matrices.shape != (len(corners), 4, 4):
        raise ValueError(f"matrices must be ({len(corners)}, 4, 4), got {matrices.shape}")
    return corners @ matrices[:, :3, :3].transpose(0, 2, 1) + matrices[:, None, :3, 3]


def candidate_mask(wedge: StrokeWedge, boxes: ArrayLike) -> np.ndarray:
    """(N,) bool: which world bounding boxes (N, 8, 3), in `bound_box` corner order, the blade hits.

    Exact for boxes (any parallelepiped, so transformed `bound_box`es too);
    for their objects it is a superset of the hits.
    """
    boxes = np.asarray(boxes, dtype=np.float64)
    if boxes.ndim != 3 or boxes.shape[1:] != (8, 3):
        raise ValueError(f"boxes must be (N, 8, 3) corners, got {boxes.shape}")
    # Most boxes lie wholly on one side: drop them before building faces.
    distance = boxes @ wedge.plane.normal - wedge.plane.normal @ wedge.plane.point
    split = np.flatnonzero((distance.max(axis=1) > 0.0) & (distance.min(axis=1) < 0.0))
    count = len(split)
    batch = MeshBatch(
        positions=boxes[split].reshape(-1, 3),
        corner_verts=(_BOX_FACES[None] + 8 * np.arange(count)[:, None, None]).ravel(),
        face_offsets=np.arange(0, 24 * count + 1, 4),
        vertex_owner=np.repeat(np.arange(count), 8),
        face_owner=np.repeat(np.arange(count), 6),
        count=count,
    )
    hit = np.zeros(len(boxes), dtype=bool)
    hit[split[_hit_mask(wedge.rows, batch)]] = True
    return hit


def confirm_hits(wedge: StrokeWedge, batch: MeshBatch) -> np.ndarray:
    """(batch.count,) bool: which of the batch's meshes the blade hits."""
    return _hit_mask(wedge.rows, batch)


def confirm_hit(
    wedge: StrokeWedge,
    positions: ArrayLike,
    corner_verts: ArrayLike,
    face_offsets: ArrayLike,
    matrix_world: ArrayLike | None = None,
) -> bool:
    """Whether the blade hits one mesh.

    `positions` are world space, or local to `matrix_world` when it is given:
    then the wedge is moved into the mesh's space instead of moving every
    vertex (affine functions pulled back by the matrix keep their signs and
    their interpolation along edges).
    """
    positions, corner_verts, face_offsets = _checked_mesh(positions, corner_verts, face_offsets)
    rows = wedge.rows
    if matrix_world is not None:
        matrix = np.asarray(matrix_world, dtype=np.float64)
        if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
            raise ValueError(f"matrix_world must be a finite 4x4 matrix, got shape {matrix.shape}")
        rows = rows @ matrix
    batch = MeshBatch(
        positions=positions,
        corner_verts=corner_verts,
        face_offsets=face_offsets,
        vertex_owner=np.zeros(len(positions), dtype=np.int64),
        face_owner=np.zeros(len(face_offsets) - 1, dtype=np.int64),
        count=1,
    )
    return bool(_hit_mask(rows, batch)[0])


def _hit_mask(rows: np.ndarray, batch: MeshBatch) -> np.ndarray:
    """Per mesh of the batch: split by the plane and cut inside the wedge (module docstring)."""
    distance = batch.positions @ rows[0, :3] + rows[0, 3]
    above = np.zeros(batch.count, dtype=bool)
    below = np.zeros(batch.count, dtype=bool)
    above[batch.vertex_owner[distance > 0.0]] = True
    below[batch.vertex_owner[distance < 0.0]] = True

    # Each face edge runs from a corner to the face's next corner.
    corner_side = (distance > 0.0)[batch.corner_verts]
    following = next_corners(batch.face_offsets)
    crossing = np.flatnonzero(corner_side != corner_side[following])
    if len(crossing) == 0:
        return np.zeros(batch.count, dtype=bool)
    face = np.searchsorted(batch.face_offsets, crossing, side="right") - 1
    next_corner = following[crossing]

    # Wedge bounds at the crossing points; d0 - d1 != 0 since the sides differ.
    v0 = batch.corner_verts[crossing]
    v1 = batch.corner_verts[next_corner]
    t = distance[v0] / (distance[v0] - distance[v1])
    bounds0 = batch.positions[v0] @ rows[1:, :3].T + rows[1:, 3]
    bounds1 = batch.positions[v1] @ rows[1:, :3].T + rows[1:, 3]
    bounds = bounds0 + t[:, None] * (bounds1 - bounds0)

    # A face crosses the plane an even number of times; joining each crossing
    # to the next one of its face (cyclically) covers the segment between the
    # outermost two, exactly the cut of a convex face.
    index = np.arange(len(crossing))
    starts_face = np.ones(len(crossing), dtype=bool)
    starts_face[1:] = face[1:] != face[:-1]
    face_first = np.maximum.accumulate(np.where(starts_face, index, 0))
    partner = np.append(index[1:], 0)
    ends_face = np.append(starts_face[1:], True)
    partner[ends_face] = face_first[ends_face]

    segment_hits = _segments_enter(bounds, bounds[partner])
    hit = np.zeros(batch.count, dtype=bool)
    hit[batch.face_owner[face[segment_hits]]] = True
    return hit & above & below


def _segments_enter(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(K,) bool: whether segments with bound values `start`, `end` (K, 3) reach where all are >= 0."""
    hits = np.zeros(len(start), dtype=bool)
    # Most cut segments lie wholly outside some bound; clip only the rest.
    maybe = np.flatnonzero(np.all(np.maximum(start, end) >= 0.0, axis=1))
    start, end = start[maybe], end[maybe]
    start_in = start >= 0.0
    end_in = end >= 0.0
    denominator = np.where(start_in != end_in, start - end, 1.0)
    t = start / denominator
    lower = np.where(start_in, 0.0, t)  # entering the bound's side at t
    upper = np.where(end_in, 1.0, t)  # leaving it at t
    hits[maybe] = lower.max(axis=1) <= upper.min(axis=1)
    return hits


def _checked_mesh(
    positions: ArrayLike, corner_verts: ArrayLike, face_offsets: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    positions = np.asarray(positions, dtype=np.float64)
    corner_verts = np.asarray(corner_verts, dtype=np.int64)
    face_offsets = np.asarray(face_offsets, dtype=np.int64)
    if positions.ndim != 2 or positions.shape[1:] != (3,):
        raise ValueError(f"positions must be (V, 3), got {positions.shape}")
    if corner_verts.ndim != 1 or face_offsets.ndim != 1 or len(face_offsets) == 0:
        raise ValueError("corner_verts must be (L,) and face_offsets (F + 1,)")
    if face_offsets[0] != 0 or face_offsets[-1] != len(corner_verts):
        raise ValueError("face_offsets must start at 0 and end at the corner count")
    if np.any(np.diff(face_offsets) < 3):
        raise ValueError("every face needs at least 3 corners")
    if len(corner_verts) and (corner_verts.min() < 0 or corner_verts.max() >= len(positions)):
        raise ValueError("corner_verts index past the positions")
    return positions, corner_verts, face_offsets
