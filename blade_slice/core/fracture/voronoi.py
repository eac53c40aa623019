"""Voronoi cells: a mesh cut into the cells of a set of seed points, each capped like any cut.

A cell is the mesh clipped by the bisector planes between its seed and the
other seeds, keeping the side toward its own seed: what Cell Fracture builds
with `bmesh.ops.bisect_plane`, here with the core's `slice_mesh`. The other
seeds are taken nearest first, and a seed at distance d can clip the cell only
if d / 2 is less than the cell's bounding radius about its seed, which shrinks
with every clip: the first seed beyond twice that radius ends the cell. A
margin moves each bisector toward the cell's seed by margin / 2, so
neighbouring cells are `margin` apart.

Every cap face is tagged with the id of its bisector (the same id on both
sides), which is how touching cells are found afterwards (`contacts`).
"""

from __future__ import annotations

import time
from collections.abc import Generator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..mesh.mass import volume_and_center
from ..mesh.mesh_data import MeshData
from ..mesh.parts import split_parts
from ..slice.slicer import slice_mesh
from .contacts import tag_caps
from .planes import CAP_EDGE_FLAG, CAP_FACE_FLAG, PLANE_TAG, Piece, ShatterResult

# Seeds closer than this fraction of the mesh's size are one seed: their bisector is not a plane.
SEED_SPACING = 1e-9


@dataclass
class CellResult(ShatterResult):
    cells: list[int] = field(default_factory=list)  # the seed of each piece
    cell_cuts: list[int] = field(default_factory=list)  # per seed, how many of `planes` (in order) cut its cell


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
    return _steps(flagged(mesh), seeds, float(margin), separate_parts, plane_ids, slice_options)


def _steps(
    mesh: MeshData, seeds: np.ndarray, margin: float, separate: bool, plane_ids: int, slice_options: dict[str, Any]
) -> Generator[tuple[int, int], None, CellResult]:
    result = CellResult([])
    count = len(seeds)
    for i in range(count):
        began = time.perf_counter()
        planes_before = len(result.planes)
        cell = _cell(mesh, seeds, i, margin, plane_ids, slice_options, result)
        result.cell_cuts.append(len(result.planes) - planes_before)
        if cell is not None:
            for piece_mesh in [part.mesh for part in split_parts(cell)] if separate else [cell]:
                result.pieces.append(finished(piece_mesh))
                result.cells.append(i)
        result.cut_seconds.append(time.perf_counter() - began)
        result.cut_sizes.append(mesh.num_faces)
        yield i + 1, count
    return result


def bisector_id(i: int, j: int, count: int, first: int) -> int:
    """One id per pair of seeds, the same from either side."""
    a, b = min(i, j), max(i, j)
    return first + a * count + b


def _cell(
    mesh: MeshData,
    seeds: np.ndarray,
    i: int,
    margin: float,
    plane_ids: int,
    slice_options: dict[str, Any],
    result: CellResult,
) -> MeshData | None:
    seed = seeds[i]
    offsets = seeds - seed
    distance = np.linalg.norm(offsets, axis=1)
    spacing = SEED_SPACING * max(float(np.ptp(mesh.positions, axis=0).max()), 1e-300)
    order = np.argsort(distance, kind="stable")
    order = order[distance[order] > spacing]
    cell = mesh
    radius = _radius(cell, seed)
    for j in order:
        reach = 0.5 * (distance[j] - margin)
        if reach >= radius:
            break  # this seed's bisector, and every farther one, passes beyond the cell
        normal = -offsets[j] / distance[j]
        along = (cell.positions - seed) @ normal
        if along.min() >= -reach:
            continue  # the cell lies wholly on its seed's side
        if along.max() <= -reach:
            return None  # wholly on the other side: the seed lies outside the mesh
        point = seed - reach * normal
        cut = slice_mesh(cell, point, normal, keep="UPPER", **slice_options)  # the far side is not built
        result.planes.append((point, normal))
        if cut.missed:  # every vertex within the cut's snapping tolerance of the plane on one side
            if cut.upper.is_empty():
                return None
            continue
        cell = cut.upper
        cell.attributes[CAP_FACE_FLAG].data[cut.upper_cap_faces] = True
        cell.attributes[CAP_EDGE_FLAG].data[cut.upper_cap_edges] = True
        tag_caps(cell, cut.upper_cap_faces, bisector_id(i, int(j), len(seeds), plane_ids))
        radius = _radius(cell, seed)
    return cell


def _radius(mesh: MeshData, seed: np.ndarray) -> float:
    return float(np.sqrt(((mesh.positions - seed) ** 2).sum(axis=1).max(initial=0.0)))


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
    cap_faces = np.flatnonzero(mesh.attributes[CAP_FACE_FLAG].data)
    cap_edges = np.flatnonzero(mesh.attributes[CAP_EDGE_FLAG].data)
    volume, center = volume_and_center(mesh)
    return Piece(mesh, cap_faces, cap_edges, volume, center)
