"""Volume, centre of mass and inertia of a closed polygon mesh.

Faces are fan-triangulated from their first corner, which is exact for planar
faces, concave ones included: the signed fan triangles cover the polygon once.
Each triangle and a reference point span a signed tetrahedron, whose volume,
first and second moments have closed forms (Tonon, "Explicit exact formulas
for the 3-D tetrahedron inertia tensor", 2004); the solid is their sum.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from .mesh_data import MeshData, check_positions
from .ragged import fan_corners, leading_triangles, pair_keys
from .transforms import unit_exponent
from .welding import position_classes

# Vertices this fraction of the mesh's size apart count as one when telling whether it is closed (seams).
_SEAM_TOLERANCE = 1e-6
_Scaled = TypeVar("_Scaled", float, np.ndarray)  # a sum (np.float64 is a float) or an array of them
_Rows = Sequence[np.ndarray] | np.ndarray  # x, y and z rows


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of a solid of uniform density.

    `inertia` is the (3, 3) inertia tensor about `center_of_mass`, in the mesh's
    axes; `mass` is `density * volume`; `area` is the surface area.
    """

    volume: float
    mass: float
    center_of_mass: np.ndarray
    inertia: np.ndarray
    area: float


def _fan_triangles(mesh: MeshData) -> np.ndarray:
    """Corner indices (T, 3) of each face's fan from its first corner, in face order."""
    return np.stack(fan_corners(mesh.face_offsets), axis=1)


def fan_vertices(mesh: MeshData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex indices (intp, contiguous: numpy gathers by them without a conversion) of the fan triangles' three
    corners, in face order.

    The leading run of triangles (a triangle mesh, or a half of one: its whole faces come first) is read as
    three strided views; the faces after it are fanned at once (`ragged.fan_corners`).
    """
    return _fan_vertices(mesh.corner_verts, mesh.face_offsets)


def _fan_vertices(cv: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    faces = len(offsets) - 1
    lead = faces if int(offsets[-1]) == 3 * faces else leading_triangles(offsets)
    corners = [cv[k : 3 * lead : 3] for k in range(3)]
    if lead < faces:
        tail = [cv.take(t, mode="clip") for t in fan_corners(offsets[lead:])]
        corners = [np.concatenate([c, t]) for c, t in zip(corners, tail)] if lead else tail
    a, b, c = (corner.astype(np.intp) for corner in corners)
    return a, b, c


def _triangle_points(mesh: MeshData) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Fan triangle vertices as (3, T, 3) float64 around the bounding-box centre, times 2**k; each
    triangle's face; that centre; k (`unit_exponent`: a mesh far from unit size is measured at unit size)."""
    positions = np.asarray(mesh.positions, dtype=np.float64)
    reference = 0.5 * positions.min(axis=0) + 0.5 * positions.max(axis=0)  # halves first: no overflow
    relative = positions - reference
    exponent = unit_exponent(relative)
    times_power_of_two(relative, exponent)
    triangles = _fan_triangles(mesh)
    faces = np.repeat(np.arange(mesh.num_faces), mesh.face_sizes - 2)
    return relative[mesh.corner_verts[triangles.T]], faces, reference, exponent


def times_power_of_two(values: np.ndarray, power: int) -> None:
    """`values *= 2**power` in place, exactly as `np.ldexp` scales them: by multiplying by the power, which is
    exact (or rounds once, into subnormals) and one vector pass, where `np.ldexp` calls libm's `ldexpf`/`scalbn`
    element by element (some 65 instructions each: 10M for Suzanne's halves). A power the dtype cannot hold
    as a normal number is left to `np.ldexp`."""
    if not power:
        return
    limits = np.finfo(values.dtype)
    if limits.minexp <= power < limits.maxexp:
        values *= values.dtype.type(math.ldexp(1.0, power))
    else:
        np.ldexp(values, power, out=values)


def _scaled_back(value: _Scaled, power: int, what: str) -> _Scaled:
    """`value * 2**power`, or ValueError when that is beyond float64."""
    if isinstance(value, float):  # a sum: math's ldexp costs a tenth of numpy's with its error state
        try:
            return math.ldexp(value, power)
        except OverflowError:
            raise ValueError(f"the {what} of this mesh overflows float64 (the mesh is too large)") from None
    with np.errstate(over="ignore"):
        result = np.ldexp(value, power)
    if not np.isfinite(result).all():
        raise ValueError(f"the {what} of this mesh overflows float64 (the mesh is too large)")
    return result


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    # Row-wise cross product of (T, 3) arrays; several times faster than np.cross here.
    return np.column_stack(
        [
            u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1],
            u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
            u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0],
        ]
    )


def _face_areas(points: np.ndarray, faces: np.ndarray, face_count: int) -> np.ndarray:
    # Summing the fan's cross products before taking the length keeps concave faces right.
    crossed = 0.5 * _cross(points[1] - points[0], points[2] - points[0])
    vector_areas = np.stack([np.bincount(faces, crossed[:, k], face_count) for k in range(3)], axis=1)
    return np.linalg.norm(vector_areas, axis=1)


def surface_area(mesh: MeshData, face_mask: np.ndarray | None = None) -> float:
    """Total area of the (planar) faces, or of those where `face_mask` is True."""
    if face_mask is not None:
        face_mask = np.asarray(face_mask, dtype=bool)
        if face_mask.shape != (mesh.num_faces,):
            raise ValueError(f"face_mask has shape {face_mask.shape}, the mesh has {mesh.num_faces} faces")
    mesh.validate()
    if mesh.num_faces == 0:
        return 0.0
    points, faces, _, exponent = _triangle_points(mesh)
    areas = _face_areas(points, faces, mesh.num_faces)
    return float(_scaled_back(areas.sum() if face_mask is None else areas[face_mask].sum(), -2 * exponent, "area"))


def _tetrahedron_moments(points: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume, first moment (3,) and second moment (3, 3) = integral of p p^T of the
    signed tetrahedra spanned by the origin and each triangle (a, b, c)."""
    a, b, c = points
    volumes = np.einsum("ti,ti->t", a, _cross(b, c)) / 6.0
    corner_sum = a + b + c
    first = volumes @ corner_sum / 4.0
    # Over a tetrahedron with vertices p_i: integral p p^T = V / 20 (sum p_i p_i^T + s s^T), s = sum p_i.
    second = sum((p.T * volumes) @ p for p in (a, b, c, corner_sum)) / 20.0
    return float(volumes.sum()), first, second


def mass_properties(mesh: MeshData, density: float = 1.0) -> MassProperties:
    """Volume, mass, centre of mass, inertia tensor (about the centre of mass) and area.

    Computed in float64 around the centre of the bounding box, so meshes far
    from the origin keep their precision. The mesh should be closed and
    outward-facing; an inward-facing one gives a negative volume and mass. For
    an open mesh the result is still the signed sum of the tetrahedra from the
    bounding-box centre to the faces, as if every hole were closed by a cone
    to that centre. When the volume is zero (an empty or flat mesh) the centre
    of mass is that centre (zeros for an empty mesh) and the inertia is zero.
    """
    if not np.isfinite(density):
        raise ValueError(f"density must be a finite number, got {density!r}")
    mesh.validate()
    if mesh.num_faces == 0:
        return MassProperties(0.0, 0.0, np.zeros(3), np.zeros((3, 3)), 0.0)
    points, faces, reference, k = _triangle_points(mesh)
    area = float(_scaled_back(_face_areas(points, faces, mesh.num_faces).sum(), -2 * k, "area"))
    volume, first, second = _tetrahedron_moments(points)
    extent = float(np.ptp(points.reshape(-1, 3), axis=0).max())
    if abs(volume) <= 1e-12 * extent**3:
        volume = float(_scaled_back(volume, -3 * k, "volume"))
        return MassProperties(
            volume, float(_scaled_back(density * volume, 0, "mass")), reference, np.zeros((3, 3)), area
        )
    center = first / volume
    central = second - volume * np.outer(center, center)
    inertia = np.trace(central) * np.eye(3) - central
    volume = float(_scaled_back(volume, -3 * k, "volume"))
    return MassProperties(
        volume,
        float(_scaled_back(density * volume, 0, "mass")),
        np.ldexp(center, -k) + reference,
        _scaled_back(density * inertia, -5 * k, "inertia"),
        area,
    )


def volume_and_center(mesh: MeshData) -> tuple[float, np.ndarray]:
    """Signed volume and centre of mass only: what placing and weighing a fragment needs.

    The same tetrahedra as `mass_properties` without the second moments and
    areas, computed coordinate by coordinate on contiguous arrays (gathering
    whole (T, 3) rows is several times slower), around the bounding box's centre
    at unit size. The products are in the positions' own precision (Blender's
    float32 halves the work) and the sums in float64; where the tetrahedra
    cancel out (an open or flat mesh) a float32 mesh is summed again in float64.
    A mesh without volume gets the centre of its bounding box.
    """
    return volumes_and_centers([mesh])[0]


def volumes_and_centers(meshes: Sequence[MeshData]) -> list[tuple[float, np.ndarray]]:
    """`volume_and_center` of each of `meshes` (the pieces of a cut), the same to float rounding.

    Small meshes of one dtype are measured in one pass over them all: a small mesh costs mostly per numpy call,
    and the pass makes its calls once. A mesh above `_JOINED_FACES` faces is measured alone: it costs per
    element, and joining it would copy it.
    """
    batches: dict[object, list[int]] = {}
    for i, mesh in enumerate(meshes):
        if mesh.num_faces:
            key = mesh.positions.dtype if mesh.num_faces <= _JOINED_FACES else i
            batches.setdefault(key, []).append(i)
    found: dict[int, tuple[float, np.ndarray]] = {}
    for batch in batches.values():
        found.update(zip(batch, _solid_volumes_and_centers([meshes[i] for i in batch])))
    return [found.get(i, (0.0, np.zeros(3))) for i in range(len(meshes))]


_JOINED_FACES = 20_000


def _solid_volumes_and_centers(meshes: Sequence[MeshData]) -> list[tuple[float, np.ndarray]]:
    """`volumes_and_centers` of meshes with faces, their positions of one dtype."""
    vertex_starts = list(itertools.accumulate((mesh.num_vertices for mesh in meshes), initial=0))
    triangle_starts = list(itertools.accumulate((mesh.num_corners - 2 * mesh.num_faces for mesh in meshes), initial=0))
    if len(meshes) == 1:
        positions, corner_verts, face_offsets = meshes[0].positions, meshes[0].corner_verts, meshes[0].face_offsets
    else:  # one mesh of them all, each numbered after the ones before
        corner_starts = itertools.accumulate((mesh.num_corners for mesh in meshes), initial=0)
        positions = np.concatenate([mesh.positions for mesh in meshes])
        corner_verts = np.concatenate([mesh.corner_verts + start for mesh, start in zip(meshes, vertex_starts)])
        face_offsets = np.concatenate(
            [mesh.face_offsets[:-1] + start for mesh, start in zip(meshes, corner_starts)] + [[len(corner_verts)]]
        )
    columns = positions.T.copy()  # (3, V) rows: contiguous, in the positions' dtype
    lo = np.minimum.reduceat(columns, vertex_starts[:-1], axis=1).astype(np.float64)  # (3, meshes)
    hi = np.maximum.reduceat(columns, vertex_starts[:-1], axis=1).astype(np.float64)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        for mesh in meshes:
            check_positions(mesh.positions)  # names the vertex
    # The reference is a value of the positions' dtype, so each coordinate's offset from it is exact or nearly.
    offset = (0.5 * lo + 0.5 * hi).astype(positions.dtype)
    reference = offset.astype(np.float64)
    half_extent = np.maximum(hi - reference, reference - lo).max(axis=0).tolist()
    # float32 products of coordinates far from 1 would overflow: each mesh is measured at unit size
    exponents = [-math.frexp(size)[1] for size in half_extent]
    for i, k in enumerate(exponents):
        rows = columns[:, vertex_starts[i] : vertex_starts[i + 1]]
        rows -= offset[:, i, None]
        times_power_of_two(rows, k)
    terms = cone_terms(*(columns.take(i, axis=1, mode="clip") for i in _fan_vertices(corner_verts, face_offsets)))
    results = []
    for i, (k, size) in enumerate(zip(exponents, half_extent)):
        # Each mesh's sums over its own triangles (in face order, so one run each), pairwise as alone.
        own = terms[:, triangle_starts[i] : triangle_starts[i + 1]]
        totals = own.sum(axis=1, dtype=np.float64)
        if positions.dtype != np.float64 and abs(totals[0]) < _CANCELLED * np.abs(own[0]).sum(dtype=np.float64):
            exact = meshes[i].positions.T.astype(np.float64) - reference[:, i, None]
            times_power_of_two(exact, k)
            totals = _cone_sums(exact, fan_vertices(meshes[i]))
        volume = float(totals[0]) / 6.0
        if abs(volume) <= 1e-12 * (2.0 * math.ldexp(size, k)) ** 3:  # no volume: the centre of its box
            results.append((_scaled_back(volume, -3 * k, "volume"), reference[:, i].copy()))
        else:
            center = np.ldexp(totals[1:] / (24.0 * volume), -k) + reference[:, i]
            results.append((_scaled_back(volume, -3 * k, "volume"), center))
    return results


# Below this fraction of the tetrahedra's summed sizes, a float32 volume is summed again in float64.
_CANCELLED = 1e-3


def _cone_sums(columns: np.ndarray, corners: tuple[np.ndarray, ...]) -> np.ndarray:
    """(4,): six times the signed volume and 24 times the first moment of the tetrahedra from the origin to the
    fan triangles, for coordinate rows `columns`; products in their dtype, sums in float64."""
    # Indices come from a validated mesh; "clip" skips numpy's bounds check, which halves the time.
    return cone_terms(*(columns.take(i, axis=1, mode="clip") for i in corners)).sum(axis=1, dtype=np.float64)


def cone_terms(a: _Rows, b: _Rows, c: _Rows) -> np.ndarray:
    """(4, T): six times the signed volume and 24 times the first moment of each tetrahedron from the origin to a
    triangle (a, b, c), given as their x, y and z rows (a (3, T) array or three arrays); in the rows' dtype."""
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = a, b, c
    # det(a, b, c) as a . ((b - a) x (c - a)): the edges are short, so float32 keeps each product's precision.
    ux, uy, uz = bx - ax, by - ay, bz - az
    wx, wy, wz = cx - ax, cy - ay, cz - az
    terms = np.empty((4, len(ax)), ax.dtype)
    det = terms[0]
    np.multiply(ax, uy * wz - uz * wy, out=det)
    det += ay * (uz * wx - ux * wz)
    det += az * (ux * wy - uy * wx)
    for row, (p, q, r) in zip(terms[1:], ((ax, bx, cx), (ay, by, cy), (az, bz, cz))):
        np.multiply(det, p + q + r, out=row)
    return terms


def column_ranges(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lowest and highest value in each column of (n, k) `points`, for n >= 1.

    numpy reduces a few columns along axis 0 slowly (12 us for 600 rows of 3); a transposed copy reduces
    along its rows several times faster.
    """
    rows_of_columns = points.T.copy()
    return rows_of_columns.min(axis=1), rows_of_columns.max(axis=1)


def extent(positions: np.ndarray) -> np.ndarray:
    """The bounding box's size along each axis, in the positions' dtype (zeros for no positions)."""
    if not len(positions):
        return np.zeros(3, positions.dtype)
    low, high = column_ranges(positions)
    return high - low


def is_closed(mesh: MeshData) -> bool:
    """Whether `mesh` encloses a volume: every edge has an even number of faces once vertices at one position
    (a split at UV seams or hard edges) are welded. A mesh without faces is not closed.

    Only the edges with an odd number of faces are welded, so a closed mesh costs one count of its corners.
    """
    if mesh.num_faces == 0:
        return False
    uses = np.bincount(mesh.corner_edges, minlength=mesh.num_edges)
    odd = np.flatnonzero(uses & 1)  # a count's parity: `% 2` of int64 costs 4x as long
    if not len(odd):
        return True
    ends = mesh.edges[odd]
    vertices, local = np.unique(ends, return_inverse=True)
    size = float(extent(mesh.positions).max())
    welded = position_classes(mesh.positions[vertices].astype(np.float64), _SEAM_TOLERANCE * size)
    a, b = welded[local.reshape(-1, 2)].T
    keep = a != b  # an edge welded onto a point has no length: it bounds nothing
    # One integer per pair: `np.unique` of rows sorts them as opaque records, several times slower.
    _, counts = np.unique(pair_keys(a[keep], b[keep], len(vertices)), return_counts=True)
    return bool((counts % 2 == 0).all())
