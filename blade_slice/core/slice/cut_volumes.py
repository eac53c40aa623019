"""Each half's volume and centre of mass, from the cut rather than from a second pass over the half.

A half's faces are the input's faces it keeps whole, then its pieces of the crossed faces, then its caps
(`half_mesh`). Its tetrahedra (`core.mesh.mass.MomentFrame`) are summed in the input mesh's frame: those
of its whole faces from the input's own vertices, by a mask over the input's faces, and those of its
pieces and caps, which are few, from the half. For a closed half this is `volume_and_center` of the half.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..mesh.mass import MomentFrame, fan_vertices, volume_and_center
from ..mesh.mesh_data import MeshData


@dataclass
class CutVolumes:
    """Worked out on first use, and once: a cut whose caller does not weigh its halves pays nothing."""

    mesh: MeshData  # the mesh as cut (its crossed non-planar faces fanned)
    whole: dict[int, np.ndarray]  # per half (1, -1): the input's faces it keeps whole, which come first in it
    halves: dict[int, MeshData]
    exponent: int = 0  # the cut saw the mesh scaled by 2**exponent (`at_unit_scale`); the figures are unscaled
    _input: _InputMoments | None = field(default=None, repr=False)
    _known: dict[int, tuple[float, np.ndarray]] = field(default_factory=dict, repr=False)

    def of(self, h: int) -> tuple[float, np.ndarray]:
        """Half `h`'s signed volume and centre of mass."""
        if h not in self._known:
            volume, center = self._measured(h)
            self._known[h] = float(np.ldexp(volume, -3 * self.exponent)), np.ldexp(center, -self.exponent)
        return self._known[h]

    def _measured(self, h: int) -> tuple[float, np.ndarray]:
        half, whole = self.halves[h], self.whole[h]
        if half.num_faces == 0:
            return 0.0, np.zeros(3)
        if self._input is None:
            self._input = _InputMoments.of(self.mesh)
        frame = self._input.frame
        moments = self._input.of_faces(whole)
        made = np.arange(np.count_nonzero(whole), half.num_faces)
        if len(made):
            corners = fan_vertices(half, made)
            # The made faces' own corner positions, in the input's frame: a, b, c of each triangle in turn.
            made_axes = frame.axes(half.positions[np.concatenate(corners)])
            a, b, c = np.arange(3 * len(corners[0])).reshape(3, -1)
            moments += frame.moments(made_axes, (a, b, c))
        volume, center = frame.volume_and_center(moments)
        if center is frame.reference:  # no volume: the centre of the half's own box, as for any mesh
            return volume_and_center(half)
        return volume, center


@dataclass(frozen=True)
class _InputMoments:
    """The moments of each fan triangle of the input, in its frame, for both halves to sum by a mask."""

    frame: MomentFrame
    volumes: np.ndarray  # (T,) six times each triangle's tetrahedron's volume
    sums: np.ndarray  # (3, T) its corners' coordinate sums
    face_of: np.ndarray | None  # the face of each triangle, None for a mesh of triangles alone (in face order)

    @classmethod
    def of(cls, mesh: MeshData) -> _InputMoments:
        frame, axes = MomentFrame.around(mesh.positions)
        sizes = mesh.face_sizes
        triangle = sizes == 3
        face_of = None
        if not triangle.all():  # fan_vertices' order: the triangles, then the other faces' fans
            others = np.flatnonzero(~triangle)
            face_of = np.concatenate([np.flatnonzero(triangle), np.repeat(others, sizes[others] - 2)])
        return cls(frame, *frame.triangle_moments(axes, fan_vertices(mesh)), face_of)

    def of_faces(self, mask: np.ndarray) -> np.ndarray:
        """The summed moments of the faces in `mask`."""
        weights = np.where(mask if self.face_of is None else mask[self.face_of], self.volumes, 0.0)
        return np.concatenate([[weights.sum()], self.sums @ weights])
