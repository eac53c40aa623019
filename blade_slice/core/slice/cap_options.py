"""What a cut's caps get besides their shape: material, and the UV projection and which maps get it."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..mesh.mass import column_ranges
from ..mesh.mesh_data import MeshData
from .gather import columns
from .plane_basis import plane_basis

CAP_UV_MODES = ("BOUNDS", "WORLD")
# The `uv_matrix` of a cut given none (read only, shared): its caps' corners are projected as they are.
IDENTITY = np.eye(4)
IDENTITY.flags.writeable = False


@dataclass(frozen=True)
class CapOptions:
    enabled: bool
    material_index: int
    uv_mode: str  # one of CAP_UV_MODES
    uv_size: float
    uv_matrix: np.ndarray  # 4x4 mesh to world
    uv_normal_matrix: np.ndarray  # 3x3: normals to world, the inverse transpose
    uv_maps: frozenset[str]  # UV maps that get the cap projection

    def uv_frame(self, cap_normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The axes a cap facing `cap_normal` is projected on: the plane of its world normal (`plane_basis`).
        The cap facing the other way is projected on (-e1, e2), exactly: every step of this is odd in the normal."""
        world_normal = self.uv_normal_matrix @ cap_normal
        # The length as `np.linalg.norm` finds it, without its wrapper.
        return plane_basis(world_normal / math.sqrt(world_normal.dot(world_normal)))

    def uvs(self, positions: np.ndarray, frame: tuple[np.ndarray, np.ndarray]) -> CapProjection:
        """Planar projection of cap corners at `positions` in world space on the axes `frame` (`uv_frame`)."""
        m = self.uv_matrix
        p = positions if m is IDENTITY else positions @ m[:3, :3].T + m[:3, 3]
        e1, e2 = frame
        return CapProjection(columns(p @ e1, p @ e2) / self.uv_size, self.uv_mode == "BOUNDS")


class CapProjection:
    """Cap corners projected on a frame (`CapOptions.uvs`): their UVs, and those of the same corners projected
    on the frame turned the other way (`CapOptions.uv_frame`), as the other half's cap is."""

    def __init__(self, projected: np.ndarray, bounds: bool):
        self._projected = projected
        self._lo: np.ndarray | None = None
        if bounds:  # 'BOUNDS': the box's corner to 0, its longer side to 1
            self._lo, self._hi = column_ranges(projected)
            extent = float((self._hi - self._lo).max())
            self._extent = extent if extent > 0 else 1.0

    @property
    def uv(self) -> np.ndarray:
        if self._lo is None:
            return self._projected
        return (self._projected - self._lo) / self._extent

    def turned(self, corners: np.ndarray) -> np.ndarray:
        """The UVs of these `corners` projected on (-e1, e2): each product with -e1 is exactly the negated one,
        and so the box's corners."""
        projected = self._projected.take(corners, axis=0)
        np.negative(projected[:, 0], out=projected[:, 0])
        if self._lo is None:
            return projected
        lo = np.array([-self._hi[0], self._lo[1]])
        return (projected - lo) / self._extent


def projected_uv_maps(mesh: MeshData, names: Iterable[str] | None) -> frozenset[str]:
    """The UV maps that get the cap projection: those `names` (all the mesh's UV maps when None)."""
    uv_maps = {name for name, attr in mesh.attributes.items() if attr.is_uv_map}
    if names is None:
        return frozenset(uv_maps)
    names = [names] if isinstance(names, str) else list(names)
    unknown = [name for name in names if name not in uv_maps]
    if unknown:
        raise ValueError(
            f"cap_uv_maps names {unknown}, which the mesh does not have as UV maps (it has {sorted(uv_maps)})"
        )
    return frozenset(names)
