"""Which side of the plane each vertex and face of a mesh lies on."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh.mesh_data import MeshData
from ..mesh.ragged import corners_of_faces, leading_triangles, next_corner_of
from .gather import lookup


@dataclass(frozen=True)
class PlaneSides:
    """Each vertex's signed distance to the plane and its side: -1, +1, or 0 when it is closer than
    `snap_distance` (it is then on the plane, distance 0)."""

    point: np.ndarray
    normal: np.ndarray  # unit
    distance: np.ndarray
    side: np.ndarray  # int8
    snap_distance: float

    @classmethod
    def of(cls, positions: np.ndarray, point: np.ndarray, normal: np.ndarray, tolerance: float) -> PlaneSides:
        """`tolerance` is a fraction of the mesh's extent along the normal."""
        distance = along(positions, normal)  # a fresh array: measured from the plane in place
        distance -= float(point @ normal)
        snap_distance = tolerance * _size(positions, distance)
        near = np.abs(distance) <= snap_distance
        if near.any():
            distance[near] = 0.0
        # The sign as int8 from two masks: `np.sign` makes a float64 array first.
        side = (distance > 0).view(np.int8) - (distance < 0).view(np.int8)
        return cls(point, normal, distance, side, snap_distance)

    def face_range(self, mesh: MeshData, face_size: int, lead: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Highest and lowest vertex side of every face; `face_size` is the faces' corner count when all
        have the same, else 0; `lead` the faces from the first that are triangles, when known."""
        if not mesh.num_faces:
            return np.zeros(0, np.int8), np.zeros(0, np.int8)
        if face_size:
            # All faces the same size (a triangulated or all-quad mesh): columns beat reduceat.
            hi, lo = np.empty(mesh.num_faces, np.int8), np.empty(mesh.num_faces, np.int8)
            _rows_range(self._corner_rows(mesh.corner_verts, face_size, mesh.num_faces), hi, lo)
            return hi, lo
        starts = mesh.face_offsets[:-1]
        lead = leading_triangles(mesh.face_offsets) if lead is None else lead
        if mesh.num_faces < _COLUMNS_FROM or 5 * (mesh.num_faces - lead) <= mesh.num_faces:
            # A leading run of triangles (a piece of a triangle mesh) as rows of three, the faces after it by
            # reduceat: no gather.
            hi, lo = np.empty(mesh.num_faces, np.int8), np.empty(mesh.num_faces, np.int8)
            if lead:
                _rows_range(self._corner_rows(mesh.corner_verts, 3, lead), hi[:lead], lo[:lead])
            if lead < mesh.num_faces:
                tail_side = lookup(self.side, mesh.corner_verts[3 * lead :])
                tail_starts = starts[lead:] - 3 * lead
                hi[lead:] = np.maximum.reduceat(tail_side, tail_starts)
                lo[lead:] = np.minimum.reduceat(tail_side, tail_starts)
            return hi, lo
        corner_side = lookup(self.side, mesh.corner_verts)
        # Mostly triangles: every face's first three corners as columns, the larger faces' corners by reduceat
        # (reduceat costs ~25 ns a face: 1.2 ms for 50k faces, 0.24 ms this way).
        hi = corner_side.take(starts)
        lo = hi.copy()
        for k in (1, 2):
            column = corner_side.take(starts + k)
            np.maximum(hi, column, out=hi)
            np.minimum(lo, column, out=lo)
        larger = (mesh.face_offsets[1:] - starts > 3).nonzero()[0]
        if len(larger):
            corners, _, offsets = corners_of_faces(mesh.face_offsets, larger)
            larger_side = corner_side.take(corners)
            hi[larger] = np.maximum.reduceat(larger_side, offsets[:-1])
            lo[larger] = np.minimum.reduceat(larger_side, offsets[:-1])
        return hi, lo

    def _corner_rows(self, corner_verts: np.ndarray, size: int, faces: int) -> np.ndarray:
        """(size, faces): the sides of the first `faces` faces' corners, each face of `size` corners, one row per
        corner of a face."""
        return side_rows(self.side, corner_verts[: size * faces].reshape(faces, size))

    def flat_faces_to_lower(self, mesh: MeshData, flat: np.ndarray) -> np.ndarray:
        """Of the faces lying in the plane (`flat`), those that bound the lower half: a face lying in the
        plane bounds the half it faces away from, so one facing +normal tops the lower half."""
        result = np.zeros(mesh.num_faces, dtype=bool)
        faces = flat.nonzero()[0]
        if not len(faces):
            return result
        corners, face_of, _ = corners_of_faces(mesh.face_offsets, faces)
        p = mesh.positions[mesh.corner_verts[corners]].astype(np.float64)
        q = mesh.positions[mesh.corner_verts[next_corner_of(mesh.face_offsets, corners, faces[face_of])]]
        area_vectors = np.zeros((len(faces), 3))
        np.add.at(area_vectors, face_of, np.cross(p, q))
        result[faces] = area_vectors @ self.normal >= 0
        return result


# OpenBLAS runs a matrix-vector product of more than 9,216 multiply-adds on several threads, whose waking costs
# far more than the product on a busy machine (626 fracture cuts: 15-190 ms threaded, ~10 ms in blocks).
_ONE_THREAD_ROWS = 3_000


def along(positions: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """`positions @ normal`, in blocks of rows that BLAS multiplies on one thread (the same values)."""
    if len(positions) <= _ONE_THREAD_ROWS:
        return positions @ normal
    out = np.empty(len(positions))
    for start in range(0, len(positions), _ONE_THREAD_ROWS):
        np.matmul(positions[start : start + _ONE_THREAD_ROWS], normal, out=out[start : start + _ONE_THREAD_ROWS])
    return out


def side_rows(side: np.ndarray, index: np.ndarray) -> np.ndarray:
    """(k, n): `side` at an (n, k) `index`, transposed. Each row gathered apart from `_ROWS_FROM` rows of `index`
    on: numpy compares contiguous int8 rows 32 at a time and columns of (n, k) rows one byte at a time, which
    outweighs the extra gathers' calls there (three of a triangle's: 56 -> 47 us at 10k faces, 7 -> 10 us at 500).
    Block by block, so that the index is read once from memory (the 1M sphere's rows one by one: 0.92x)."""
    if len(index) < _ROWS_FROM:
        return lookup(side, index).T
    rows = np.empty(index.shape[::-1], np.int8)
    for start in range(0, len(index), _ROW_BLOCK):
        block = index[start : start + _ROW_BLOCK]
        for k, row in enumerate(rows):
            side.take(block[:, k], out=row[start : start + _ROW_BLOCK], mode="clip")  # valid by construction
    return rows


_ROWS_FROM = 4_000
_ROW_BLOCK = 1 << 14  # rows of the index read at once: the block stays in cache for its k gathers


def _rows_range(rows: np.ndarray, hi: np.ndarray, lo: np.ndarray) -> None:
    """Each column's highest and lowest value of a (k >= 2, n) array, into `hi` and `lo`: row by row."""
    np.maximum(rows[0], rows[1], out=hi)
    np.minimum(rows[0], rows[1], out=lo)
    for row in rows[2:]:
        np.maximum(hi, row, out=hi)
        np.minimum(lo, row, out=lo)


# Faces from which three columns and the larger faces apart cost less than reducing every face's corners (where
# fewer than four faces in five lead as triangles).
_COLUMNS_FROM = 2_000


def _size(positions: np.ndarray, dist: np.ndarray) -> float:
    """The mesh's extent along the normal, which snapping is relative to; for a mesh lying in the
    plane, its largest coordinate range. (Whole columns of a (V, 3) array reduce slowly.)"""
    if not len(dist):
        return 1e-30
    extent = float(dist.max() - dist.min())  # `np.ptp`, without its wrapper
    if extent <= 0.0:
        extent = float(np.ptp(positions))
    return max(extent, 1e-30)
