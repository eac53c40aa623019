"""Voronoi cells: a mesh cut into the cells of a set of seed points, each capped like any cut.

A cell is the mesh clipped by the bisector planes between its seed and the
other seeds, keeping the side toward its own seed: what Cell Fracture builds
with `bmesh.ops.bisect_plane`, here with the core's `slice_mesh`. A margin
moves each bisector toward the cell's seed by margin / 2, so neighbouring
cells are `margin` apart.

Cuts are shared where they can be (`cells.plan`): one cut of a piece along the
bisector of two neighbouring seeds gives both their sides, and every cell
wholly on one side is built from that smaller half. From its piece, a cell is
clipped by the bisectors of its polytope's neighbours, nearest first, then by
any other that still crosses it (rarely one); a seed at distance d can clip it
only if d / 2 is less than its bounding radius about its seed, which shrinks
with every clip. A cell found touching a shared cut that is not its own bisector (the
plan is a guide) is clipped again from the whole mesh, so cells are exactly
what clipping each from the whole mesh gives.

Every cap face is tagged with the id of its bisector (the same id on both
sides), which is how touching cells are found afterwards (`contacts`).
"""

from __future__ import annotations

import time
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..mesh.mass import volume_and_center
from ..mesh.mesh_data import MeshData
from ..mesh.parts import split_parts
from ..slice.slicer import slice_mesh
from .cells import Plan, cell_polytopes, plan
from .contacts import tag_caps
from .planes import CAP_EDGE_FLAG, CAP_FACE_FLAG, PLANE_TAG, Piece, ShatterResult, diagonal

# Seeds closer than this fraction of the mesh's size are one seed: their bisector is not a plane.
SEED_SPACING = 1e-9
# A cell this close (of the mesh's size) to a shared cut it was not meant to meet may have met it: it is
# clipped again from the whole mesh. Above the cut's snapping tolerance (1e-6 of the extent it cuts).
PATH_CLEARANCE = 2e-6
# Bisectors a cell is measured against in one product: enough to find the next that cuts it at once (the nearest
# usually does), few enough that a large piece is not measured against many it will never reach.
_CANDIDATES_AT_ONCE = 8
# A product of more multiply-adds than this wakes OpenBLAS's threads, which costs more than it saves on a busy
# machine ((25,000 x 3) by (3 x 8): 0.8 ms, 0.2 ms on one thread): a large cell takes fewer bisectors at once.
_ONE_THREAD_PRODUCT = 65_536


@dataclass
class CellResult(ShatterResult):
    cells: list[int] = field(default_factory=list)  # the seed of each piece
    # per seed, the planes (point, normal) its cell has caps on, nearest its seed first: what bounds it
    cell_planes: list[list[tuple[np.ndarray, np.ndarray]]] = field(default_factory=list)


def voronoi_steps(
    mesh: MeshData,
    seeds: ArrayLike,
    *,
    margin: float = 0.0,
    separate_parts: bool = True,
    plane_ids: int = 0,
    **slice_options: Any,
) -> Generator[tuple[int, int], None, CellResult]:
    """The cells of `seeds` one at a time: yields (cells done, cells planned), returns a CellResult whose
    pieces are the cells (one piece per connected part with `separate_parts`), in the order of their seeds.

    `mesh` may carry the cap flags and tags of earlier cuts (recursion); `plane_ids` is the first bisector
    id to use. Seeds whose cell is empty (outside the mesh) give no piece. Checked before the first step.
    """
    seeds = np.asarray(seeds, dtype=np.float64).reshape(-1, 3)
    if not len(seeds):
        raise ValueError("Voronoi cells need at least one seed point")
    if not np.isfinite(seeds).all():
        raise ValueError("the seed points must be finite")
    if not (np.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a non-negative distance, got {margin!r}")
    mesh.validate()
    return _steps(_Cells(flagged(mesh), seeds, float(margin), plane_ids, slice_options), separate_parts)


def _steps(cells: _Cells, separate: bool) -> Generator[tuple[int, int], None, CellResult]:
    count = len(cells.seeds)
    built: dict[int, MeshData | None] = {}
    seconds, sizes = [], []
    began = time.perf_counter()
    for i, cell, faces in cells.walk(cells.plan(), cells.mesh, []):
        built[i] = cell
        now = time.perf_counter()
        seconds.append(now - began)
        sizes.append(faces)
        began = now
        yield len(built), count
    result = CellResult([], cells.planes, seconds, sizes)
    for i in range(count):
        cell = built[i]
        result.cell_planes.append(cells.bounding_planes(i, cell))
        if cell is not None:
            for piece_mesh in [part.mesh for part in split_parts(cell)] if separate else [cell]:
                result.pieces.append(finished(piece_mesh))
                result.cells.append(i)
    return result


def bisector_id(i: int, j: int, count: int, first: int) -> int:
    """One id per pair of seeds, the same from either side."""
    a, b = min(i, j), max(i, j)
    return first + a * count + b


# A step of the plan's path to a piece: the plane (point, normal toward the kept side) and its two seeds.
_PathStep = tuple[np.ndarray, np.ndarray, int, int]


class _Cells:
    """The cells of one mesh: the plan, the shared cuts it makes, and each cell clipped from its piece."""

    def __init__(self, mesh: MeshData, seeds: np.ndarray, margin: float, plane_ids: int, slice_options: dict[str, Any]):
        self.mesh, self.seeds, self.margin = mesh, seeds, margin
        self.plane_ids, self.slice_options = plane_ids, slice_options
        self.size = diagonal(mesh)
        # A triangle mesh's cells have only flat faces (pieces of triangles, and caps): no cut tests them.
        self.planar = bool(mesh.num_faces) and int(mesh.face_sizes.max()) == 3
        self.spacing = SEED_SPACING * max(self.size, 1e-300)
        self.neighbours: list[np.ndarray] | None = None  # per seed, those whose bisectors bound its polytope
        self.planes: list[tuple[np.ndarray, np.ndarray]] = []  # every cut made, in order
        self.cut_planes: dict[int, list[tuple[int, np.ndarray, np.ndarray]]] = {}  # per seed: (tag, point, normal)

    def plan(self) -> Plan:
        positions = self.mesh.positions if self.mesh.num_vertices else np.zeros((1, 3))
        low, high = positions.min(axis=0), positions.max(axis=0)
        polytopes = cell_polytopes(self.seeds, low, high, self.margin, self.spacing)
        self.neighbours = [polytope.neighbours for polytope in polytopes]
        return plan(self.seeds, polytopes, list(range(len(self.seeds))), self.size)

    def walk(self, node: Plan, piece: MeshData, path: list[_PathStep]) -> Iterator[tuple[int, MeshData | None, int]]:
        """(seed, its cell or None, faces of the piece it was clipped from) for every cell of `node`."""
        for i in node.cells:
            yield i, *self._checked(i, piece, path)
        if node.split is None:
            return
        a, b = node.split.a, node.split.b
        point = 0.5 * (self.seeds[a] + self.seeds[b])
        normal = (self.seeds[a] - self.seeds[b]) / np.linalg.norm(self.seeds[a] - self.seeds[b])
        upper, lower = self._halves(piece, point, normal, a, b)
        yield from self.walk(node.split.upper, upper, path + [(point, normal, a, b)])
        yield from self.walk(node.split.lower, lower, path + [(point, -normal, a, b)])
        if node.crossing is not None:
            yield from self.walk(node.crossing, piece, path)

    def bounding_planes(self, i: int, cell: MeshData | None) -> list[tuple[np.ndarray, np.ndarray]]:
        """The planes that cut seed i's cell and left caps on it, nearest the seed first."""
        if cell is None:
            return []
        present = set(np.unique(cell.attributes[PLANE_TAG].data).tolist())
        kept = [(p, n) for tag, p, n in self.cut_planes.get(i, []) if tag in present]
        return sorted(kept, key=lambda plane: abs(float((self.seeds[i] - plane[0]) @ plane[1])))

    def _halves(
        self, piece: MeshData, point: np.ndarray, normal: np.ndarray, a: int, b: int
    ) -> tuple[MeshData, MeshData]:
        """Both sides of the bisector of a and b (toward a first), one cut for the cells of either side."""
        if piece.is_empty():
            return piece, piece
        cut = slice_mesh(piece, point, normal, checked=True, planar=self.planar, **self.slice_options)
        if cut.missed:
            return cut.upper, cut.lower
        self.planes.append((point, normal))
        tag = bisector_id(a, b, len(self.seeds), self.plane_ids)
        for half, faces, edges in (
            (cut.upper, cut.upper_cap_faces, cut.upper_cap_edges),
            (cut.lower, cut.lower_cap_faces, cut.lower_cap_edges),
        ):
            _mark_caps(half, faces, edges, tag)
        if self.margin == 0.0:  # the bisector bounds a's and b's cells themselves
            self.cut_planes.setdefault(a, []).append((tag, point, normal))
            self.cut_planes.setdefault(b, []).append((tag, point, -normal))
        return cut.upper, cut.lower

    def _checked(self, i: int, piece: MeshData, path: list[_PathStep]) -> tuple[MeshData | None, int]:
        """Seed i's cell clipped from `piece`; clipped from the whole mesh instead when a cut on the path
        to `piece` may have touched it (the plan's polytopes are a guide, not a proof)."""
        done = {b if a == i else a for _, _, a, b in path if i in (a, b)} if self.margin == 0.0 else set()
        cell = self._cell(i, piece, done)
        if path and (cell is None or not self._clear(cell, i, path)):
            self.cut_planes.pop(i, None)
            return self._cell(i, self.mesh, set()), self.mesh.num_faces
        return cell, piece.num_faces

    def _clear(self, cell: MeshData, i: int, path: list[_PathStep]) -> bool:
        """Whether `cell` lies off every plane on the path that is not one of its own bisectors."""
        guard = PATH_CLEARANCE * self.size
        for point, normal, a, b in path:
            if self.margin == 0.0 and i in (a, b):
                continue
            if float(((cell.positions - point) @ normal).min(initial=np.inf)) <= guard:
                return False
        return True

    def _cell(self, i: int, piece: MeshData, done: set[int]) -> MeshData | None:
        """Seed i's cell within `piece`: clipped by every bisector that crosses it, except those in `done`
        (already cut on the way to `piece`); its polytope's neighbours first, each part nearest first."""
        seeds, margin = self.seeds, self.margin
        seed = seeds[i]
        offsets = seeds - seed
        distance = np.linalg.norm(offsets, axis=1)
        order = np.argsort(distance, kind="stable")
        order = order[distance[order] > self.spacing]
        if self.neighbours is not None:  # the polytope's neighbours first: the others then rarely cut
            bounding = np.zeros(len(seeds), dtype=bool)
            bounding[self.neighbours[i]] = True
            order = np.concatenate([order[bounding[order]], order[~bounding[order]]])
        if done:
            order = order[[j not in done for j in order.tolist()]]
        reaches = 0.5 * (distance[order] - margin)
        normals = -offsets[order] / distance[order, None]
        cell = piece
        relative, radius = _about(cell, seed)
        start = 0  # candidates before it are done with for this cell
        while start < len(order):
            # Of the next few candidates whose bisector reaches into the cell, the first that cuts it.
            at_once = max(1, min(_CANDIDATES_AT_ONCE, _ONE_THREAD_PRODUCT // (3 * len(relative) + 1)))
            near = start + (reaches[start:] < radius).nonzero()[0][:at_once]
            if not len(near):
                break  # every other bisector passes beyond the cell
            along = normals[near] @ relative.T  # a row per bisector: numpy reduces rows 3-4x faster than columns
            cuts = (along.min(axis=1, initial=np.inf) < -reaches[near]).nonzero()[0]
            if not len(cuts):
                start = int(near[-1]) + 1  # the cell lies wholly on its seed's side of each
                continue
            k = int(near[cuts[0]])
            if along[cuts[0]].max() <= -reaches[k]:
                return None  # wholly on the other side: the seed lies outside the mesh
            start = k + 1
            j, reach, normal = int(order[k]), float(reaches[k]), normals[k]
            point = seed - reach * normal
            # keep="UPPER": the far side is not built
            cut = slice_mesh(cell, point, normal, checked=True, keep="UPPER", planar=self.planar, **self.slice_options)
            self.planes.append((point, normal))
            if cut.missed:  # every vertex within the cut's snapping tolerance of the plane on one side
                if cut.upper.is_empty():
                    return None
                continue
            cell = cut.upper
            tag = bisector_id(i, j, len(seeds), self.plane_ids)
            _mark_caps(cell, cut.upper_cap_faces, cut.upper_cap_edges, tag)
            self.cut_planes.setdefault(i, []).append((tag, point, normal))
            relative, radius = _about(cell, seed)
        return cell


def _mark_caps(mesh: MeshData, cap_faces: np.ndarray, cap_edges: np.ndarray, tag: int) -> None:
    mesh.attributes[CAP_FACE_FLAG].data[cap_faces] = True
    mesh.attributes[CAP_EDGE_FLAG].data[cap_edges] = True
    tag_caps(mesh, cap_faces, tag)


def _about(mesh: MeshData, seed: np.ndarray) -> tuple[np.ndarray, float]:
    """The mesh's positions relative to `seed`, and its bounding radius about it."""
    relative = mesh.positions - seed
    return relative, float(np.sqrt(np.einsum("ij,ij->i", relative, relative).max(initial=0.0)))  # sum(axis=1): 2x


def flagged(mesh: MeshData) -> MeshData:
    """A shallow copy of `mesh` carrying the cap flags and the bisector tags (copies: the caller's mesh is
    untouched); those it has already are kept."""
    copy = replace(mesh, attributes=dict(mesh.attributes), trusted=True)  # validated by the caller
    for name, domain, data_type, fill in (
        (CAP_FACE_FLAG, "FACE", "BOOLEAN", False),
        (CAP_EDGE_FLAG, "EDGE", "BOOLEAN", False),
        (PLANE_TAG, "FACE", "INT", -1),
    ):
        if name not in copy.attributes:
            dtype = bool if data_type == "BOOLEAN" else np.int32
            copy.add_attribute(name, domain, np.full(copy.domain_size(domain), fill, dtype=dtype), data_type)
    return copy


def finished(mesh: MeshData) -> Piece:
    """A piece of `mesh` with its cap faces and edges read from the flags (the flags and tags stay on it)."""
    cap_faces = mesh.attributes[CAP_FACE_FLAG].data.nonzero()[0]
    cap_edges = mesh.attributes[CAP_EDGE_FLAG].data.nonzero()[0]
    volume, center = volume_and_center(mesh)
    return Piece(mesh, cap_faces, cap_edges, volume, center)
