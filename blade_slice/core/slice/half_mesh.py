"""The geometry and topology of one half: its whole faces first, then its pieces of the crossed faces,
then its caps; and where each of its elements comes from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh.mesh_data import MeshData
from ..mesh.ragged import leading_triangles
from .cap import CapFaces
from .extended_ids import cap_edges_in_half
from .face_split import Pieces
from .gather import Picked, mapped
from .kept import Kept
from .layout import CutLayout


@dataclass(frozen=True)
class HalfSources:
    """Where the elements of one half come from: what its attributes are gathered by. (Not `Kept`'s numbering
    of the cut's elements: a big cut's numbering is megabytes, freed before the attributes are made.)"""

    h: int  # its side: 1 upper, -1 lower
    vertices: Picked  # the mesh vertices it keeps; the crossings follow them
    edges: Picked  # the mesh edges it keeps; the halves of crossed edges follow them, then its new edges
    crossed_halves: np.ndarray  # the crossed edge of each half of one it keeps, in order
    new_edge_count: int  # its chords and its caps' new edges, after the halves of crossed edges
    faces: Picked  # the mesh faces it keeps whole
    corners: Picked  # their corners
    pieces: Pieces  # its pieces of the crossed faces, in order
    caps: CapFaces | None  # its cap faces, after the pieces; None when it has none
    cap_edges: np.ndarray  # its edges between its caps and its side faces

    @property
    def cap_count(self) -> int:
        return self.caps.count if self.caps is not None else 0


def build_half(h: int, layout: CutLayout, caps: CapFaces | None) -> tuple[MeshData, HalfSources]:
    """Half `h` without attributes, and where its elements come from."""
    mesh, K = layout.mesh, layout.K
    kept = Kept.of(h, layout)
    faces = Picked.of(layout.whole[h])
    pieces = layout.pieces.select(h)
    whole_count, size, piece_count = len(faces.index), layout.face_size, pieces.count
    new_count = piece_count + (caps.count if caps is not None else 0)
    # One int32 array of offsets, the whole faces' then the new faces': no copy to concatenate or convert.
    if size:
        corners = Picked(faces.index, size)
        offsets = np.arange(0, (whole_count + 1 + new_count) * size, size, dtype=np.int32)
    else:
        sizes = layout.face_sizes
        corners = whole_corners(mesh.face_offsets, sizes, layout.whole[h], faces.index, layout.lead)
        offsets = np.empty(whole_count + 1 + new_count, dtype=np.int32)
        # The whole faces in the leading run of triangles (`whole_corners`) are rows of three; only those after
        # it are gathered.
        split = len(corners.index)
        np.multiply(np.arange(split + 1, dtype=np.int32), 3, out=offsets[: split + 1])
        sizes.take(faces.index[split:]).cumsum(out=offsets[split + 1 : whole_count + 1])
        offsets[split + 1 : whole_count + 1] += 3 * split
    # The pieces' and the caps' own offsets, after the whole faces'.
    pieces_end = whole_count + 1 + piece_count
    np.add(pieces.offsets[1:], offsets[whole_count], out=offsets[whole_count + 1 : pieces_end])
    if caps is not None:
        np.add(caps.offsets[1:], offsets[pieces_end - 1], out=offsets[pieces_end:])
    cap_verts = kept.vertex_map[caps.vertices] if caps is not None else None
    cap_edges = None
    if caps is not None:  # without new cap edges (the usual cap) every cap edge is an extended edge
        cap_edges = (
            cap_edges_in_half(caps.edges, kept.edge_map, kept.edge_count)
            if len(caps.new_edges)
            else kept.edge_map.take(caps.edges)
        )
    corner_verts = mapped(
        kept.vertex_map, [corners.take(mesh.corner_verts), layout.piece_verts[kept.piece_elements]], cap_verts
    )
    corner_edges = mapped(kept.edge_map, [corners.take(mesh.corner_edges), kept.piece_edges], cap_edges)

    positions = kept.mesh_vertices.joined(
        mesh.positions, layout.crossings.positions.astype(mesh.positions.dtype, copy=False)
    )
    # Its mesh edges, its halves of crossed edges and its chords (one mask over them), its caps' new edges.
    new_edges = [kept.mesh_edges.take(mesh.edges), layout.cut_edge_verts[kept.cut_edges]]
    if caps is not None and len(caps.new_edges):
        new_edges.append(caps.new_edges)
    edge_verts = mapped(kept.vertex_map, new_edges)
    out = MeshData(positions, corner_verts, offsets, edge_verts, corner_edges, trusted=True)
    crossed_halves = layout.halves_of_crossed[kept.cut_edges[: 2 * K]]
    chords = len(new_edges[1]) - len(crossed_halves)
    new_edge_count = chords + (len(caps.new_edges) if caps is not None else 0)
    sources = HalfSources(
        h,
        kept.mesh_vertices,
        kept.mesh_edges,
        crossed_halves,
        new_edge_count,
        faces,
        corners,
        pieces,
        caps,
        _cap_edges(kept, caps),
    )
    return out, sources


def whole_corners(
    face_offsets: np.ndarray, sizes: np.ndarray, whole: np.ndarray, index: np.ndarray, lead: int | None = None
) -> Picked:
    """The corners, in order, of the faces `index` (intp), the set entries of the mask `whole`.

    Those in the mesh's leading run of `lead` triangles (most faces of a piece of a triangle mesh; found when
    not given) are picked as rows of three, by face, with no index per corner (a half's three gathers 7-30 %
    faster); only the faces after the run go by the mask repeated per corner, which costs 5 ns a face.
    """
    if lead is None:
        lead = leading_triangles(face_offsets)
    split = int(index.searchsorted(lead))
    if split == len(index):
        return Picked(index, 3)
    tail = whole[lead:].repeat(sizes[lead:]).nonzero()[0]
    tail += 3 * lead
    return Picked(index[:split], 3, tail)


def _cap_edges(kept: Kept, caps: CapFaces | None) -> np.ndarray:
    """The half's edges between its caps and its side faces."""
    if caps is None:
        return np.zeros(0, np.int64)
    if not len(caps.boundary_new_edges):
        return kept.edge_map.take(caps.boundary_edges).astype(np.int64)
    return np.concatenate([kept.edge_map[caps.boundary_edges], kept.edge_count + caps.boundary_new_edges]).astype(
        np.int64
    )
