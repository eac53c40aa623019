"""A piece's volume and centre of mass from sums over its faces, carried from piece to piece through the cuts.

A closed mesh's volume and first moments are sums over its faces, each face's fan of tetrahedra to one
reference point. A half keeps most of its piece's faces whole (`SliceResult.upper_kept_faces`), so its sums
are the piece's values of those faces plus those of its few new faces (pieces of crossed faces, caps): no
pass over the whole half, as `mass.volume_and_center` makes.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..mesh.mass import cone_terms, fan_vertices
from ..mesh.mesh_data import MeshData
from ..mesh.ragged import offsets_from_sizes


@dataclass(frozen=True)
class FaceMoments:
    """Per face of a mesh, 6 times its fan's signed volume to `reference` and 24 times its first moment."""

    reference: np.ndarray  # (3,)
    values: np.ndarray  # (4, faces): rows, so that sums and gathers run along contiguous memory

    @classmethod
    def of(cls, mesh: MeshData, reference: np.ndarray) -> FaceMoments:
        # Every face: coordinate rows gathered by the fans' vertices (contiguous), not (T, 3) rows transposed.
        rows = np.empty((3, mesh.num_vertices))
        np.subtract(mesh.positions.T, reference[:, None], out=rows)  # in float64, straight into rows
        a, b, c = (rows.take(verts, axis=1, mode="clip") for verts in fan_vertices(mesh))
        return cls(reference, _per_face(cone_terms(a, b, c), mesh.face_sizes))

    def of_halves(self, halves: list[tuple[MeshData, np.ndarray]]) -> list[FaceMoments]:
        """The moments of each `(half, kept_faces)`, a cut's half of this mesh whose first faces are this one's
        `kept_faces` (indices, ascending); the halves' new faces are summed in one pass."""
        new = _faces_values([(half, len(kept)) for half, kept in halves], self.reference)
        moments = []
        for (half, kept), values in zip(halves, new):
            joined = np.empty((4, half.num_faces))
            # Row by row into place: `compress` or `take` along axis 1 is 6-8x slower at 25k faces.
            for row, source in zip(joined, self.values):
                source.take(kept, out=row[: len(kept)], mode="clip")
            joined[:, len(kept) :] = values
            moments.append(FaceMoments(self.reference, joined))
        return moments

    def volume_and_center(
        self, box: Callable[[], tuple[np.ndarray, np.ndarray]], reach: float
    ) -> tuple[float, np.ndarray]:
        """`mass.volume_and_center` of these moments' mesh, from the sums. `box()` gives the corners of its box,
        which tell a mesh without volume: it is asked only when the volume is too small to tell by `reach`, a
        length no shorter than the box's longest side (`math.inf`: always)."""
        if not self.values.shape[1]:
            return 0.0, np.zeros(3)
        totals = self.values.sum(axis=1)
        volume = float(totals[0]) / 6.0
        if abs(volume) <= 1e-12 * reach**3:
            lo, hi = (corner.astype(np.float64) for corner in box())
            if abs(volume) <= 1e-12 * float((hi - lo).max()) ** 3:
                return volume, 0.5 * lo + 0.5 * hi  # no volume: the centre of its box
        return volume, totals[1:] / (24.0 * volume) + self.reference


def _faces_values(meshes: list[tuple[MeshData, int]], reference: np.ndarray) -> list[np.ndarray]:
    """(4, faces) per mesh, for its faces from the given one on: each face's 6 x volume and 24 x first moment of
    its fan's tetrahedra to `reference`. The meshes' faces are summed in one pass (fewer calls), reading only
    those faces (not every face's size)."""
    corners, offset_parts, counts, total = [], [np.zeros(1, np.int64)], [], 0
    for mesh, first in meshes:
        offsets = mesh.face_offsets[first:]
        begin = int(offsets[0])
        corners.append((mesh.positions, mesh.corner_verts[begin:]))
        offset_parts.append(offsets[1:] + (total - begin))  # moved to the joined corners
        counts.append(len(offsets) - 1)
        total += int(offsets[-1]) - begin
    # Coordinate by coordinate, as `mass.volume_and_center`: contiguous rows of the corners' positions, the
    # meshes' corners gathered side by side and measured from `reference` straight into rows.
    points = np.empty((total, 3), dtype=meshes[0][0].positions.dtype)
    start = 0
    for positions, verts in corners:
        positions.take(verts, axis=0, out=points[start : start + len(verts)])
        start += len(verts)
    rows = np.empty((3, total))
    np.subtract(points.T, reference[:, None], out=rows)
    # Each face's fan from its first corner (`ragged.fan_corners`), by its first triangle's index, which the sum
    # per face reads too: face f's triangle j is (s, s + 1 + j, s + 2 + j), s its first corner.
    offsets = np.concatenate(offset_parts, dtype=np.int64)
    starts = offsets[:-1]
    fan_sizes = offsets[1:] - starts - 2
    first_triangles = np.zeros(len(starts) + 1, np.int64)
    fan_sizes.cumsum(out=first_triangles[1:])
    second = (starts + 1 - first_triangles[:-1]).repeat(fan_sizes)
    second += np.arange(len(second))
    a, b, c = (rows.take(corner, axis=1) for corner in (starts.repeat(fan_sizes), second, second + 1))
    terms = cone_terms(a, b, c)
    values = terms if len(second) == len(starts) else np.add.reduceat(terms, first_triangles[:-1], axis=1)
    bounds = list(itertools.accumulate(counts, initial=0))
    return [values[:, start:end] for start, end in zip(bounds[:-1], bounds[1:])]  # `np.split`, without its wrapper


def _per_face(per_triangle: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Per-triangle values of faces' fans (faces of `sizes` corners, in order) summed per face."""
    if per_triangle.shape[1] == len(sizes):  # triangles only: one per face
        return per_triangle
    if not len(sizes):
        return np.zeros((4, 0))
    return np.add.reduceat(per_triangle, offsets_from_sizes(sizes - 2)[:-1], axis=1)
