"""What one half keeps of the extended edges and vertices, and the numbers they get in it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gather import Picked, ranked
from .layout import CutLayout


@dataclass(frozen=True)
class Kept:
    # Per extended edge after the mesh's (`CutLayout.cut_edge_verts`): the crossed edges' halves it keeps, and
    # its chords.
    cut_edges: np.ndarray
    vertex_map: np.ndarray  # extended vertex -> vertex of the half
    edge_map: np.ndarray  # extended edge -> edge of the half
    edge_count: int  # extended edges kept; new cap edges follow them
    piece_elements: slice | np.ndarray  # the piece elements in its pieces (`Pieces.elements_of`)
    piece_edges: np.ndarray  # extended edge from each of those elements to the next
    mesh_vertices: Picked  # the mesh's own vertices it keeps (the first `vertex_map` numbers)
    mesh_edges: Picked  # the mesh's own edges it keeps (the first `edge_map` numbers)

    @classmethod
    def of(cls, h: int, layout: CutLayout) -> Kept:
        side, mesh = layout.sides.side, layout.mesh
        crossings, contact, pieces, ids = layout.crossings, layout.contact, layout.pieces, layout.edge_ids
        smax, smin = crossings.edge_side_max, crossings.edge_side_min
        in_plane = contact.in_plane_edges
        edges = mesh.edges
        # Which extended edges it keeps (`extended_ids`), written in place: the mesh's edges, the halves of the
        # crossed ones at their first vertex and at their second, the chords.
        E, K = ids.E, layout.K
        ext_edge_in = np.empty(E + 2 * K + len(layout.chord_verts), dtype=bool)
        edge_in, halves_in, chord_in = ext_edge_in[:E], ext_edge_in[E : E + 2 * K], ext_edge_in[E + 2 * K :]
        # Edges on its side, and of the edges lying in the plane those its faces use
        # (or none does: loose ones go to both).
        if h > 0:
            np.greater_equal(smin, 0, out=edge_in)
        else:
            np.less_equal(smax, 0, out=edge_in)
        if len(in_plane):  # only where vertices lie on the plane
            used_here = np.zeros(ids.E, dtype=bool)
            on_plane = layout.on_plane[h].edge
            used_here[on_plane[ids.is_mesh_edge(on_plane)]] = True
            edge_in[in_plane] = used_here[in_plane] | contact.loose_in_plane
        np.equal(crossings.end_sides, h, out=halves_in.reshape(2, K))  # at the first vertex, then the second
        piece_elements = pieces.elements_of(h)
        pe = layout.piece_edges[piece_elements]
        if layout.paired_chords:
            chord_in[:] = True
        else:
            chord_in[:] = False
            chord_in[ids.chord_index(pe[ids.is_chord(pe)])] = True

        vert_in = np.empty(layout.vertex_ids.V + K, dtype=bool)
        np.equal(side, h, out=vert_in[: layout.vertex_ids.V])
        vert_in[layout.vertex_ids.V :] = True
        touching = contact.touching_edges
        if len(touching) or len(contact.loose_vertices):  # else no vertex lies on the plane: chords join crossings
            vert_in[edges[touching[edge_in[touching]]].ravel()] = True
            vert_in[layout.chord_verts[chord_in].ravel()] = True
            vert_in[contact.loose_vertices] = True  # in no edge: they go to both halves
        vertex_index, vertex_map = ranked(vert_in)
        edge_index, edge_map = ranked(ext_edge_in)
        return cls(
            ext_edge_in[E:],
            vertex_map,
            edge_map,
            len(edge_index),
            piece_elements,
            pe,
            Picked(vertex_index[: int(vertex_index.searchsorted(layout.vertex_ids.V))]),
            Picked(edge_index[: int(edge_index.searchsorted(ids.E))]),
        )
