"""Which pieces of a fracture touch: pieces with caps on the same cut plane, over the same place.

Each cut tags the cap faces it makes with its plane's id (`tag_caps`); both
sides of a cut get the same id, and later cuts carry the tag onto the parts of
a cap they split. Two pieces touch when both hold caps of one plane and those
caps overlap over an area: seen along the plane's normal, a point just inside
an edge of one piece's cap lies inside the other's. Caps meeting only along a
line (neighbours on one side of the plane) do not touch. A margin moves the
caps apart along the normal by `gap` at most.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..mesh.mesh_data import MeshData
from ..mesh.ragged import corner_faces
from ..slice.loops import points_in_polygon
from ..slice.plane_basis import plane_basis
from .planes import CAP_EDGE_FLAG, CAP_FACE_FLAG, PLANE_TAG

CROSSING_TOLERANCE = 1e-9  # of the caps' size squared: an edge ending on another does not cross it
SAMPLE_DEPTH = 1e-4  # how far inside a cap's edge its sample points lie, as a fraction of the cap's size

BOOKKEEPING = (CAP_FACE_FLAG, CAP_EDGE_FLAG, PLANE_TAG)


def tag_caps(mesh: MeshData, cap_faces: np.ndarray, plane_id: int) -> None:
    mesh.attributes[PLANE_TAG].data[cap_faces] = plane_id


def contacts(meshes: list[MeshData], gap: float = 0.0) -> list[tuple[int, int]]:
    """The (a, b) index pairs, a < b, of the meshes that touch, sorted."""
    ids, owners, lows, highs = [], [], [], []
    for index, mesh in enumerate(meshes):
        if PLANE_TAG not in mesh.attributes:
            continue
        plane, low, high = _cap_bounds(mesh)
        ids.append(plane)
        owners.append(np.full(len(plane), index))
        lows.append(low)
        highs.append(high)
    if not ids:
        return []
    plane, owner = np.concatenate(ids), np.concatenate(owners)
    low, high = np.concatenate(lows), np.concatenate(highs)
    order = np.lexsort((owner, plane))
    plane, owner, low, high = plane[order], owner[order], low[order], high[order]
    starts = np.concatenate([[True], plane[1:] != plane[:-1], [True]]).nonzero()[0]
    pairs: set[tuple[int, int]] = set()
    for s, e in zip(starts[:-1], starts[1:]):
        if e - s < 2:
            continue  # a plane only one piece holds caps of: its other side was cut away
        a, b = np.triu_indices(e - s, 1)
        meet = ((low[s + a] <= high[s + b] + gap) & (low[s + b] <= high[s + a] + gap)).all(axis=1)
        for i, j in zip(owner[s + a][meet].tolist(), owner[s + b][meet].tolist()):
            if i != j and (min(i, j), max(i, j)) not in pairs:
                caps = [_cap_polygons(meshes[k], int(plane[s])) for k in (i, j)]
                if _overlap(*caps):
                    pairs.add((min(i, j), max(i, j)))
    return sorted(pairs)


def without_bookkeeping(mesh: MeshData) -> MeshData:
    """`mesh` without the flags and tags the fracture kept on it (a shallow copy)."""
    attributes = {name: attr for name, attr in mesh.attributes.items() if name not in BOOKKEEPING}
    return replace(mesh, attributes=attributes, trusted=True)


def _cap_polygons(mesh: MeshData, plane_id: int) -> list[np.ndarray]:
    """The outlines (k, 3) of the mesh's cap faces tagged `plane_id`."""
    faces = (mesh.attributes[PLANE_TAG].data == plane_id).nonzero()[0]
    offsets = mesh.face_offsets
    return [mesh.positions[mesh.corner_verts[offsets[f] : offsets[f + 1]]].astype(np.float64) for f in faces]


def _overlap(first: list[np.ndarray], second: list[np.ndarray]) -> bool:
    """Whether two sets of coplanar (or parallel) polygons overlap over an area, seen along their normal."""
    normal = max((_newell(p) for p in first + second), key=np.linalg.norm)  # the sides' caps face opposite ways
    if np.linalg.norm(normal) == 0:
        return False
    e1, e2 = plane_basis(normal / np.linalg.norm(normal))
    flat = [[np.stack([p @ e1, p @ e2], axis=1) for p in polygons] for polygons in (first, second)]
    return _edges_cross(*flat) or _samples_inside(*flat) or _samples_inside(*reversed(flat))


def _edges_cross(polygons: list[np.ndarray], others: list[np.ndarray]) -> bool:
    """Whether an edge of `polygons` crosses an edge of `others` at a point inside both (2D): the outlines
    pass through each other, so the regions overlap there."""
    a = np.concatenate(polygons)
    a_end = np.concatenate([np.roll(p, -1, axis=0) for p in polygons])
    b = np.concatenate(others)
    b_end = np.concatenate([np.roll(p, -1, axis=0) for p in others])
    scale = float(np.ptp(np.concatenate([a, b]), axis=0).max())
    eps = CROSSING_TOLERANCE * scale * scale

    def side(
        p: np.ndarray, q: np.ndarray, r: np.ndarray
    ) -> np.ndarray:  # twice the signed area of (p, q, r), for every pair of an edge pq and point r
        return (q[:, None, 0] - p[:, None, 0]) * (r[..., 1] - p[:, None, 1]) - (q[:, None, 1] - p[:, None, 1]) * (
            r[..., 0] - p[:, None, 0]
        )

    on_b = side(a, a_end, b[None]), side(a, a_end, b_end[None])
    on_a = side(b, b_end, a[None]), side(b, b_end, a_end[None])
    apart_b = ((on_b[0] > eps) & (on_b[1] < -eps)) | ((on_b[0] < -eps) & (on_b[1] > eps))
    apart_a = ((on_a[0] > eps) & (on_a[1] < -eps)) | ((on_a[0] < -eps) & (on_a[1] > eps))
    return bool((apart_b & apart_a.T).any())


def _samples_inside(polygons: list[np.ndarray], others: list[np.ndarray]) -> bool:
    """Whether a point just inside an edge of one of `polygons` lies inside one of `others` (2D)."""
    for polygon in polygons:
        area = 0.5 * float(
            np.sum(polygon[:, 0] * np.roll(polygon[:, 1], -1) - np.roll(polygon[:, 0], -1) * polygon[:, 1])
        )
        if area == 0:
            continue
        edge = np.roll(polygon, -1, axis=0) - polygon
        inward = np.stack([-edge[:, 1], edge[:, 0]], axis=1) * np.sign(area)  # left of each edge of a CCW outline
        length = np.linalg.norm(inward, axis=1, keepdims=True)
        reach = SAMPLE_DEPTH * float(np.ptp(polygon, axis=0).max())
        samples = (
            polygon + 0.5 * edge + reach * np.divide(inward, length, where=length > 0, out=np.zeros_like(inward))
        )[length[:, 0] > 0]
        samples = samples[points_in_polygon(samples, polygon)]
        if any(points_in_polygon(samples, other).any() for other in others):
            return True
    return False


def _newell(polygon: np.ndarray) -> np.ndarray:
    following = np.roll(polygon, -1, axis=0)
    return np.cross(polygon, following).sum(axis=0)


def _cap_bounds(mesh: MeshData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each plane id on the mesh's caps, with the bounding box of its tagged faces."""
    tags = mesh.attributes[PLANE_TAG].data
    corner_tag = tags[corner_faces(mesh.face_offsets)]
    tagged = corner_tag >= 0
    if not tagged.any():
        return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3))
    corner_tag = corner_tag[tagged]
    points = mesh.positions[mesh.corner_verts[tagged]].astype(np.float64)
    order = np.argsort(corner_tag, kind="stable")
    corner_tag, points = corner_tag[order], points[order]
    starts = np.concatenate([[True], corner_tag[1:] != corner_tag[:-1]]).nonzero()[0]
    return (
        corner_tag[starts].astype(np.int64),
        np.minimum.reduceat(points, starts, axis=0),
        np.maximum.reduceat(points, starts, axis=0),
    )
