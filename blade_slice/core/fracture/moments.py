"""A piece's volume and centre of mass from sums over its faces, carried from piece to piece through the cuts.

A closed mesh's volume and first moments are sums over its faces, each face's fan of tetrahedra to one
reference point. A half keeps most of its piece's faces whole (`SliceResult.upper_kept_faces`), so its sums
are the piece's values of those faces plus those of its few new faces (pieces of crossed faces, caps): no
pass over the whole half, as `mass.volume_and_center` makes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh.mass import cone_terms, fan_corners
from ..mesh.mesh_data import MeshData
from ..mesh.ragged import offsets_from_sizes


@dataclass(frozen=True)
class FaceMoments:
    """Per face of a mesh, 6 times its fan's signed volume to `reference` and 24 times its first moment."""

    reference: np.ndarray  # (3,)
    values: np.ndarray  # (4, faces): rows, so that sums and gathers run along contiguous memory

    @classmethod
    def of(cls, mesh: MeshData, reference: np.ndarray) -> FaceMoments:
        return cls(reference, _face_values(mesh, np.arange(mesh.num_faces), reference))

    def of_half(self, half: MeshData, kept_faces: np.ndarray) -> FaceMoments:
        """The moments of `half`, a cut's half of this mesh whose first faces are this one's `kept_faces` (mask)."""
        kept = self.values.compress(kept_faces, axis=1)
        new = _face_values(half, np.arange(kept.shape[1], half.num_faces), self.reference)
        return FaceMoments(self.reference, np.concatenate([kept, new], axis=1))

    def volume_and_center(self, lo: np.ndarray, hi: np.ndarray) -> tuple[float, np.ndarray]:
        """`mass.volume_and_center` of these moments' mesh, from the sums; `lo`, `hi` are its box's corners."""
        if not self.values.shape[1]:
            return 0.0, np.zeros(3)
        totals = self.values.sum(axis=1)
        volume = float(totals[0]) / 6.0
        lo, hi = lo.astype(np.float64), hi.astype(np.float64)
        if abs(volume) <= 1e-12 * float((hi - lo).max()) ** 3:
            return volume, 0.5 * lo + 0.5 * hi  # no volume: the centre of its box
        return volume, totals[1:] / (24.0 * volume) + self.reference


def _face_values(mesh: MeshData, faces: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(4, len(faces)): each face's 6 x volume and 24 x first moment of its fan's tetrahedra to `reference`."""
    if not len(faces):
        return np.zeros((4, 0))
    # Coordinate by coordinate, as `mass.volume_and_center`: (3, T) rows of each corner's positions.
    a, b, c = (
        (mesh.positions.take(mesh.corner_verts.take(corner), axis=0).astype(np.float64) - reference).T
        for corner in fan_corners(mesh, faces)
    )
    per_triangle = cone_terms(a, b, c)
    if per_triangle.shape[1] == len(faces):  # triangles only: one per face
        return per_triangle
    starts = offsets_from_sizes(mesh.face_sizes.take(faces) - 2)[:-1]
    return np.add.reduceat(per_triangle, starts, axis=1)
