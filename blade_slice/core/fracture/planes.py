"""Pre-fracturing: cut a mesh into N pieces by repeated plane cuts.

The largest piece is cut next, through its centre of mass, at an orientation
drawn from a seeded generator, so the same seed gives the same pieces. A cut
reads only the piece it cuts, so cuts get cheaper as the pieces shrink.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..mesh.mass import column_ranges, surface_area, volume_and_center
from ..mesh.mesh_data import MeshData
from ..slice.plane_basis import plane_basis
from ..slice.plane_sides import along
from ..slice.slicer import slice_mesh
from .moments import FaceMoments

# Kept on faces and edges between cuts, so caps from earlier cuts stay known.
CAP_FACE_FLAG = "blade_slice:cap_face"
CAP_EDGE_FLAG = "blade_slice:cap_edge"
PLANE_TAG = "blade_slice:cap_plane"  # the id of the cut that made a cap face, when a fracture asks for it
RETRIES = 8  # other orientations to try when a plane through the centre misses (open or flat pieces)


@dataclass(frozen=True)
class ShatterOptions:
    """What a shatter is asked for, and the one home of its defaults (the operator, `shatter_object`, the bake
    command line). `jitter` and `min_size` as in `shatter_steps`; in Blender `min_size` and `view_direction` are
    world space, and `start_deactivated` makes the pieces' rigid bodies rest until something hits them."""

    pieces: int = 8
    seed: int = 0
    jitter: float = 0.3
    min_size: float = 0.0
    view_direction: tuple[float, ...] | None = None
    start_deactivated: bool = False


class ShatterCancelled(Exception):
    """Raised when the progress callback asks to stop; no pieces are returned."""


@dataclass
class Piece:
    mesh: MeshData
    cap_faces: np.ndarray
    cap_edges: np.ndarray
    volume: float
    center: np.ndarray
    moments: FaceMoments | None = None  # while it may be cut again: its volume and centre for its halves


@dataclass
class ShatterResult:
    pieces: list[Piece]
    planes: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # (point, normal) per cut
    cut_seconds: list[float] = field(default_factory=list)
    cut_sizes: list[int] = field(default_factory=list)  # faces of the piece each cut read


def shatter_mesh(
    mesh: MeshData, pieces: int, *, progress: Callable[[int, int], bool | None] | None = None, **settings: Any
) -> ShatterResult:
    """Cut `mesh` into `pieces` pieces (fewer if every piece is below `min_size`, or
    no plane through a piece splits it; a mesh without faces stays whole).

    `progress(done, total)` is called after each cut; returning True cancels
    (ShatterCancelled). The other keywords are those of `shatter_steps`.
    """
    steps = shatter_steps(mesh, pieces, **settings)
    while True:
        try:
            done, total = next(steps)
        except StopIteration as finished:
            return finished.value
        if progress is not None and progress(done, total):
            steps.close()
            raise ShatterCancelled(f"cancelled after {done} of {total} cuts")


def shatter_steps(
    mesh: MeshData,
    pieces: int,
    *,
    seed: int = ShatterOptions.seed,
    jitter: float = ShatterOptions.jitter,
    min_size: float = ShatterOptions.min_size,
    view_direction: ArrayLike | None = ShatterOptions.view_direction,
    **slice_options: Any,
) -> Generator[tuple[int, int], None, ShatterResult]:
    """The shatter one cut at a time: yields (cuts done, cuts planned), returns the ShatterResult.

    A modal operator steps it between redraws and drops it to cancel; nothing
    outside the generator changes until it returns.
    - `jitter` (0..1) moves each plane off the centre of mass along its normal,
      by up to that fraction of the piece's half-extent.
    - `min_size`: pieces whose bounding-box diagonal is smaller are not cut again.
    - `view_direction`: every plane contains this direction (cuts aligned to the view).
    - Other keywords go to `slice_mesh` (cap material, cap UVs, uv_matrix).
    The arguments are checked here, before the first step (ValueError).
    """
    if pieces < 1:
        raise ValueError(f"pieces must be at least 1, got {pieces}")
    check_cut_settings(jitter, min_size)
    view = None
    if view_direction is not None:
        view = np.asarray(view_direction, dtype=np.float64)
        if view.shape != (3,) or not np.isfinite(view).all() or np.linalg.norm(view) < 1e-12:
            raise ValueError(f"view_direction must be a non-zero 3D vector, got {view_direction!r}")
        view = view / np.linalg.norm(view)
    mesh.validate()
    return _steps(mesh, pieces, np.random.default_rng(seed), jitter, min_size, view, slice_options)


def _steps(
    mesh: MeshData,
    pieces: int,
    rng: np.random.Generator,
    jitter: float,
    min_size: float,
    view: np.ndarray | None,
    slice_options: dict[str, Any],
) -> Generator[tuple[int, int], None, ShatterResult]:
    result = ShatterResult([])
    start = _flagged(mesh)
    volume, center = volume_and_center(start)
    moments = FaceMoments.of(start, center)
    # Every face of a chain of cuts of a triangle mesh is a piece of a triangle or a cap: flat.
    slice_options = dict(slice_options, planar=bool(start.num_faces) and int(start.face_sizes.max()) == 3)
    box = _Box(start.positions)
    reach = box.reach()
    # Max-heap on size; the counter keeps equal sizes in a fixed order.
    none = np.zeros(0, np.int64)
    heap = [(-_size_key(start, volume, box, reach), 0, Piece(start, none, none, volume, center, moments), box)]
    done: list[Piece] = []
    counter = 1
    while heap and len(heap) + len(done) < pieces:
        _, _, piece, box = heapq.heappop(heap)
        if min_size > 0 and box.diagonal() < min_size:
            done.append(piece)
            continue
        began = time.perf_counter()
        halves = _cut(piece, rng, jitter, view, slice_options, result, reach)
        if halves is None:
            done.append(piece)
            continue
        result.cut_seconds.append(time.perf_counter() - began)
        result.cut_sizes.append(piece.mesh.num_faces)
        for half, box in halves:
            heapq.heappush(heap, (-_size_key(half.mesh, half.volume, box, reach), counter, half, box))
            counter += 1
        yield len(result.cut_seconds), pieces - 1
    result.pieces = [_finished(p) for p in done + [entry[2] for entry in sorted(heap, key=lambda e: e[1])]]
    return result


def check_cut_settings(jitter: float, min_size: float, names: tuple[str, str] = ("jitter", "min_size")) -> None:
    """Raise ValueError when a shatter's jitter or minimum piece size is out of range.

    `names` are what the caller calls them (the command line says --jitter).
    """
    if not 0.0 <= jitter <= 1.0:
        raise ValueError(f"{names[0]} must be between 0 and 1, got {jitter:g}")
    if not np.isfinite(min_size):
        raise ValueError(f"{names[1]} must be a finite number, got {min_size}")
    if min_size < 0:
        raise ValueError(f"{names[1]} must not be negative, got {min_size:g}")


def _cut(
    piece: Piece,
    rng: np.random.Generator,
    jitter: float,
    view: np.ndarray | None,
    slice_options: dict[str, Any],
    result: ShatterResult,
    reach: float,
) -> list[tuple[Piece, _Box]] | None:
    """The two halves of a cut of `piece`, each with its box; None when no plane splits it. `reach` is
    `_Box.reach` of the first mesh."""
    mesh = piece.mesh
    if mesh.num_faces == 0:
        return None  # pieces are made of faces: points and loose edges are not cut
    for _ in range(1 + RETRIES):
        normal = _random_normal(rng, view)
        d = along(mesh.positions, normal)
        half_extent = 0.5 * float(d.max() - d.min())
        point = piece.center + jitter * rng.uniform(-1.0, 1.0) * half_extent * normal
        cut = slice_mesh(mesh, point, normal, checked=True, **slice_options)
        if cut.missed:
            continue
        result.planes.append((point, normal))
        both = (
            (cut.upper, cut.upper_cap_faces, cut.upper_cap_edges),
            (cut.lower, cut.lower_cap_faces, cut.lower_cap_edges),
        )
        upper_kept, lower_kept = cut.upper_kept_faces, cut.lower_kept_faces
        if piece.moments is None or upper_kept is None or lower_kept is None:  # a cut that fanned non-planar faces
            face_moments = [FaceMoments.of(half, piece.center) for half, *_ in both]  # renumbers them
        else:
            face_moments = piece.moments.of_halves([(cut.upper, upper_kept), (cut.lower, lower_kept)])
        halves = []
        for (half, cap_faces, cap_edges), moments in zip(both, face_moments):
            half.attributes[CAP_FACE_FLAG].data[cap_faces] = True
            half.attributes[CAP_EDGE_FLAG].data[cap_edges] = True
            if PLANE_TAG in half.attributes:  # a fracture that finds touching pieces (`contacts`)
                half.attributes[PLANE_TAG].data[cap_faces] = len(result.planes) - 1
            box = _Box(half.positions)  # a half of a cut that did not miss has vertices
            volume, center = moments.volume_and_center(box.corners, reach)
            halves.append((Piece(half, cap_faces, cap_edges, volume, center, moments), box))
        return halves
    return None


def _random_normal(rng: np.random.Generator, view: np.ndarray | None) -> np.ndarray:
    if view is None:
        v = rng.normal(size=3)
        while _length(v) < 1e-9:
            v = rng.normal(size=3)
        return v / _length(v)
    e1, e2 = plane_basis(view)
    angle = rng.uniform(0.0, np.pi)
    return np.cos(angle) * e1 + np.sin(angle) * e2


def _flagged(mesh: MeshData) -> MeshData:
    """A shallow copy of `mesh` carrying the cap flags (copies, so the caller's mesh is untouched)."""
    flagged = replace(mesh, attributes=dict(mesh.attributes), trusted=True)  # validated by the caller
    for name, domain in ((CAP_FACE_FLAG, "FACE"), (CAP_EDGE_FLAG, "EDGE")):
        if name not in flagged.attributes:
            flagged.add_attribute(name, domain, np.zeros(flagged.domain_size(domain), dtype=bool), "BOOLEAN")
    return flagged


def _finished(piece: Piece) -> Piece:
    """The piece with every cap it got over all cuts, and the bookkeeping flags removed."""
    attributes = dict(piece.mesh.attributes)
    cap_faces = attributes.pop(CAP_FACE_FLAG).data.nonzero()[0]
    cap_edges = attributes.pop(CAP_EDGE_FLAG).data.nonzero()[0]
    mesh = replace(piece.mesh, attributes=attributes, trusted=True)  # the slicer's own result
    return Piece(mesh, cap_faces, cap_edges, piece.volume, piece.center)


def diagonal(mesh: MeshData) -> float:
    """The length of the mesh's bounding-box diagonal (0 without vertices)."""
    if mesh.num_vertices == 0:
        return 0.0
    return _diagonal(*column_ranges(mesh.positions))


def _diagonal(lo: np.ndarray, hi: np.ndarray) -> float:
    return _length(hi - lo)


def _length(v: np.ndarray) -> float:
    """`np.linalg.norm` of a vector as it finds it (in its own precision), without its wrapper."""
    return float(np.sqrt(v.dot(v)))


def _size_key(mesh: MeshData, volume: float, box: _Box, reach: float) -> float:
    """Volume, or for pieces without one (flat sheets, up to rounding), the surface area; `box` is its box,
    measured only when `reach` (`_Box.reach` of the first mesh) cannot tell a volume."""
    if abs(volume) > 1e-12 * reach**3 or abs(volume) > 1e-12 * box.diagonal() ** 3:
        return abs(volume)
    return surface_area(mesh)


class _Box:
    """A piece's bounding box, measured when first asked: most pieces' volume and size need none."""

    def __init__(self, positions: np.ndarray):
        self._positions = positions
        self._corners: tuple[np.ndarray, np.ndarray] | None = None

    def corners(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi), for a piece with vertices."""
        if self._corners is None:
            self._corners = column_ranges(self._positions)
        return self._corners

    def diagonal(self) -> float:
        return _diagonal(*self.corners()) if len(self._positions) else 0.0

    def reach(self) -> float:
        """For the first mesh: a length longer than any piece's box's diagonal. A piece's vertices are the first
        mesh's and points on its edges, so its box lies inside the first one's but for the rounding of those
        points, far below this margin."""
        if not len(self._positions):
            return 0.0
        lo, hi = self.corners()
        magnitude = max(-float(lo.min()), float(hi.max()))
        return 2.0 * (self.diagonal() + 1e-9 * magnitude)
