"""How one cut divides a mesh, worked out once and read by both halves: the crossed edges, the faces each
half keeps whole, the crossed faces' pieces, and the edges on the plane that the caps follow."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..mesh.mass import column_ranges
from ..mesh.mesh_data import MeshData
from ..mesh.ragged import corners_of_faces, next_corner_of, next_corners, pair_keys
from ..mesh.welding import position_classes
from .cap import OnPlaneEdges, mark_rims
from .extended_ids import ExtendedEdges, ExtendedVertices
from .face_split import CutContext, Pieces, piece_edge_ids, split_faces
from .gather import columns, sorted_unique
from .plane_basis import plane_basis
from .plane_sides import PlaneSides, side_rows

# Seam copies of a vertex are one position up to this fraction of the largest coordinate on each axis: 8 float32
# steps (per axis: a 5e-7 thick plate's faces are far apart for float32 on its thin axis).
WELD_ROUNDING = 2.0**-20

HALVES = (1, -1)  # upper, lower: the side of the plane each lies on


@dataclass(frozen=True)
class Crossings:
    """The mesh edges the plane crosses, and where."""

    edges: np.ndarray  # ids of the crossed edges; crossing k is extended vertex V + k
    ends: np.ndarray  # (K, 2) int64: their vertices
    t: np.ndarray  # where along each, from its first vertex
    positions: np.ndarray  # (K, 3) float64
    edge_side_max: np.ndarray  # per mesh edge: the higher and lower side of its two vertices
    edge_side_min: np.ndarray
    end_sides: np.ndarray  # (2, K): the sides of the crossed edges' first vertices, and of their second
    rank_table: np.ndarray | None  # per mesh edge: `rank`, for a small mesh

    @classmethod
    def of(cls, mesh: MeshData, sides: PlaneSides) -> Crossings:
        edges = mesh.edges
        edge_side = side_rows(sides.side, edges)  # (2, E): the first ends' sides, then the second ends'
        side_max = np.maximum(edge_side[0], edge_side[1])
        side_min = np.minimum(edge_side[0], edge_side[1])
        ids = ((side_max > 0) & (side_min < 0)).nonzero()[0]
        ends = edges.take(ids, axis=0).astype(np.int64)
        ea, eb = ends[:, 0], ends[:, 1]
        dist = sides.distance
        t = dist[ea] / (dist[ea] - dist[eb])
        pa = mesh.positions.take(ea, axis=0).astype(np.float64)
        table = None
        if mesh.num_edges <= _RANK_TABLE_EDGES:
            table = np.full(mesh.num_edges, -1, dtype=np.int64)
            table[ids] = np.arange(len(ids))
        positions = pa + t[:, None] * (mesh.positions.take(eb, axis=0) - pa)
        return cls(ids, ends, t, positions, side_max, side_min, edge_side.take(ids, axis=1), table)

    def rank(self, edges: np.ndarray) -> np.ndarray:
        """Each of the mesh `edges`' index among the crossed edges, or -1 (int64)."""
        if self.rank_table is not None:
            return self.rank_table.take(edges)
        if not len(self.edges):
            return np.full(edges.shape, -1, dtype=np.int64)
        at = np.minimum(self.edges.searchsorted(edges), len(self.edges) - 1)
        return np.where(self.edges[at] == edges, at, -1)


# Mesh edges up to which the crossed edges' ranks are a table over every edge (3 us to build, 1.5 us a lookup).
# Above, they are looked up in the crossed edges' sorted ids (10 us a lookup): a 391k-edge table costs more.
_RANK_TABLE_EDGES = 1 << 16


@dataclass(frozen=True)
class Contact:
    """Edges and vertices touching the plane: few, so the halves only look at them by index."""

    touching_edges: np.ndarray  # mesh edges with a vertex on the plane
    in_plane_edges: np.ndarray  # mesh edges with both
    loose_in_plane: np.ndarray  # per in-plane edge: no face of either half uses it (it goes to both)
    loose_vertices: np.ndarray  # vertices on the plane in no edge (they go to both halves)


@dataclass(frozen=True)
class CutLayout:
    """Everything both halves of one cut read; `extended_ids` numbers what the cut makes."""

    mesh: MeshData
    sides: PlaneSides
    face_size: int  # corners of every face when all have the same count, else 0
    face_sizes: np.ndarray  # corners per face
    lead: int  # faces from the first that are triangles (`ragged.leading_triangles`)
    crossings: Crossings
    ctx: CutContext
    vertex_ids: ExtendedVertices
    edge_ids: ExtendedEdges
    whole: dict[int, np.ndarray]  # per half (1, -1): the faces it keeps whole
    pieces: Pieces  # the crossed faces' pieces, of both halves
    piece_edges: np.ndarray  # extended edge from each piece element to the next
    piece_verts: np.ndarray  # extended vertex of each piece element
    chord_verts: np.ndarray  # (chords, 2): the extended vertices each chord joins
    # (2K + chords, 2): the extended vertices of the extended edges after the mesh's (`extended_ids`): the crossed
    # edges' halves at their first vertex, at their second, the chords; and the crossed edge of each half.
    cut_edge_verts: np.ndarray
    halves_of_crossed: np.ndarray
    paired_chords: bool  # every chord lies in a piece of each half built (`face_split._paired_chords`)
    on_plane: dict[int, OnPlaneEdges]  # per half: its directed edges on the plane, welded into nodes
    contact: Contact
    cap_axes: tuple[np.ndarray, np.ndarray]  # the frame of the upper cap, seen from below the plane

    @property
    def K(self) -> int:
        """How many edges the plane crosses."""
        return len(self.crossings.edges)

    def cap_xy(self, ids: np.ndarray) -> np.ndarray:
        """Extended vertices' coordinates in the frame both halves fill their caps in."""
        p = self.extended_positions(ids) - self.sides.point
        e1, e2 = self.cap_axes
        return columns(p @ e1, p @ e2)

    def extended_positions(self, ids: np.ndarray) -> np.ndarray:
        """Positions (float64) of extended vertices."""
        ids = np.asarray(ids, dtype=np.int64)
        crossing = self.vertex_ids.is_crossing(ids)
        if crossing.all():  # no vertex on the plane (the usual cut): a cap's corners are all crossings
            return self.crossings.positions.take(self.vertex_ids.crossing_index(ids), axis=0)
        out = np.empty((len(ids), 3))
        out[~crossing] = self.mesh.positions[ids[~crossing]]
        out[crossing] = self.crossings.positions[self.vertex_ids.crossing_index(ids[crossing])]
        return out


def lay_out(
    mesh: MeshData,
    sides: PlaneSides,
    face_size: int,
    fmax: np.ndarray,
    fmin: np.ndarray,
    face_sizes: np.ndarray,
    lead: int,
    both: bool = True,
    crossed: np.ndarray | None = None,
) -> CutLayout:
    """The layout of the cut of `mesh` whose faces' vertex sides range over `fmin..fmax`, of `face_sizes`
    corners, the first `lead` of them triangles; without `both`, for the upper half alone. `crossed`: the faces
    it crosses, when known."""
    if crossed is None:
        crossed = (fmax > 0) & (fmin < 0)
    fo = mesh.face_offsets
    crossings = Crossings.of(mesh, sides)
    ctx = CutContext(
        mesh.corner_verts,
        mesh.corner_edges,
        fo,
        functools.partial(next_corner_of, fo),
        sides.side,
        crossings.rank,
        mesh.positions,
        crossings.positions,
        sides.normal,
    )
    vertex_ids, edge_ids = ExtendedVertices(mesh.num_vertices), ExtendedEdges(mesh.num_edges, len(crossings.edges))
    on_plane_vertices = (sides.side == 0).nonzero()[0]
    # The other half's pieces and edges on the plane matter to the upper one only through vertices on the plane
    # (rims); without, a chord through a face is the same from either side.
    halves = HALVES if both or len(on_plane_vertices) else HALVES[:1]
    if len(on_plane_vertices):
        flat = (fmax == 0) & (fmin == 0)
        flat_lower = sides.flat_faces_to_lower(mesh, flat)
        whole = {
            1: ((fmin >= 0) & (fmax > 0)) | (flat & ~flat_lower),
            -1: ((fmax <= 0) & (fmin < 0)) | (flat & flat_lower),
        }
        touching = (~crossed & ((fmin == 0) | (fmax == 0))).nonzero()[0]
    else:  # every vertex on one side: a face is crossed or wholly on a side, none lies in or touches the plane
        whole = {h: fmin > 0 if h > 0 else fmax < 0 for h in halves}
        touching = np.zeros(0, np.intp)
    pieces = split_faces(ctx, crossed.nonzero()[0], halves)
    succ = next_corners(pieces.offsets)
    piece_edges, chord_verts, piece_verts, chord_elements = piece_edge_ids(
        ctx, pieces, mesh.edges, edge_ids, bool(len(on_plane_vertices)), succ
    )
    paired_chords = chord_elements is not None
    # Piece elements that lie on the plane and whose next one does too: the pieces' edges on the plane.
    if chord_elements is not None:  # with paired chords, those are the chords: an upper piece's, then a lower's
        n = pieces.upper_count
        along_of = {1: chord_elements[:n], -1: chord_elements[n:]}
    else:
        crossing = vertex_ids.is_crossing(piece_verts)
        on_plane_vertex = (
            crossing if not len(on_plane_vertices) else crossing | (sides.side[np.where(crossing, 0, piece_verts)] == 0)
        )
        along = on_plane_vertex & on_plane_vertex[succ]
        along_of = {h: _elements_along(pieces.elements_of(h), along) for h in halves}
    on_plane = {
        h: _on_plane_edges(mesh, sides.side, h, whole[h], touching, pieces, piece_edges, piece_verts, succ, along_of[h])
        for h in halves
    }
    welded = _weld_on_plane_vertices(mesh, on_plane_vertices, vertex_ids, list(on_plane.values()), crossings)
    if paired_chords and not welded:  # every half's edges on the plane are its distinct chords between crossings
        for edges in on_plane.values():
            edges.plain = True
    if len(on_plane_vertices):  # a rim is a mesh edge on the plane: without vertices there, there is none
        mark_rims(list(on_plane.values()))
    contact = _contact(mesh, on_plane_vertices, on_plane, crossings)
    cut_edge_verts, halves_of_crossed = _cut_edges(crossings, vertex_ids, chord_verts)
    return CutLayout(
        mesh,
        sides,
        face_size,
        face_sizes,
        lead,
        crossings,
        ctx,
        vertex_ids,
        edge_ids,
        whole,
        pieces,
        piece_edges,
        piece_verts,
        chord_verts,
        cut_edge_verts,
        halves_of_crossed,
        paired_chords,
        on_plane,
        contact,
        plane_basis(-sides.normal),
    )


def _cut_edges(
    crossings: Crossings, vertex_ids: ExtendedVertices, chord_verts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """`CutLayout.cut_edge_verts` and `halves_of_crossed`: once per cut, so each half takes its own by one mask."""
    K = len(crossings.edges)
    verts = np.empty((2 * K + len(chord_verts), 2), dtype=np.int64)
    crossing = vertex_ids.crossing(np.arange(K))
    verts[:K, 0] = crossings.ends[:, 0]
    verts[:K, 1] = crossing
    verts[K : 2 * K, 0] = crossing
    verts[K : 2 * K, 1] = crossings.ends[:, 1]
    verts[2 * K :] = chord_verts
    return verts, np.concatenate([crossings.edges, crossings.edges])


def _on_plane_edges(
    mesh: MeshData,
    side: np.ndarray,
    h: int,
    whole_mask: np.ndarray,
    touching: np.ndarray,
    pieces: Pieces,
    piece_edges: np.ndarray,
    piece_verts: np.ndarray,
    succ: np.ndarray,
    along: np.ndarray,
) -> OnPlaneEdges:
    """Half `h`'s directed edges that lie on the plane: the candidates for its cap boundary. `succ` is each
    piece element's next, `along` the half's piece elements that lie on the plane with their next one."""
    to = succ[along]
    # (start, end, edge, end corner, end is a crossing): the whole faces' edges on the plane, then the pieces'.
    parts = [(piece_verts[along], piece_verts[to], piece_edges[along], pieces.corner[to], pieces.crossing[to])]
    faces = touching[whole_mask[touching]]
    if len(faces):  # only where a vertex lies on the plane
        corners, face_of, _ = corners_of_faces(mesh.face_offsets, faces)
        nxt = next_corner_of(mesh.face_offsets, corners, faces[face_of])
        a, b = mesh.corner_verts[corners], mesh.corner_verts[nxt]
        flat = (side[a] == 0) & (side[b] == 0)
        edges = mesh.corner_edges[corners[flat]]
        parts.insert(0, (a[flat], b[flat], edges, nxt[flat], np.zeros(len(edges), bool)))
    # Fresh arrays, so one part's are taken as they are (no copy).
    joined = [np.concatenate([part[k] for part in parts]) for k in range(5)] if len(parts) > 1 else parts[0]
    start, end, edge, end_corner = (np.asarray(joined[k], dtype=np.int64) for k in range(4))
    return OnPlaneEdges(
        start=start,
        end=end,
        edge=edge,
        end_corner=end_corner,
        end_crossing=joined[4],
        start_node=start,  # until welded
        end_node=end,
    )


def _elements_along(elements: slice | np.ndarray, on_plane_pairs: np.ndarray) -> np.ndarray:
    """Of a half's piece `elements` (`Pieces.elements_of`), those that lie on the plane with their next one."""
    if isinstance(elements, slice):
        return on_plane_pairs[elements].nonzero()[0] + elements.start
    return (elements & on_plane_pairs).nonzero()[0]


def _weld_on_plane_vertices(
    mesh: MeshData,
    on_plane: np.ndarray,
    vertex_ids: ExtendedVertices,
    joined: list[OnPlaneEdges],
    crossings: Crossings,
) -> bool:
    """Give every vertex on the plane a node: one per point of the cut's outline; whether any two are welded.

    Seam copies meet only by position, so the mesh's own vertices that matter (those on the plane, and the
    ends of the crossed edges) are welded by position, within float32 rounding; a vertex on the plane takes
    its position's node, a crossing its edge's pair of positions. Crossings of two distinct edges stay
    apart however close they are (the tiny loop round a vertex just off the plane keeps its shape), and so
    do the ends of an edge on the plane however short it is: they are joined already.
    """
    V = vertex_ids.V
    ends = crossings.ends
    vertices = sorted_unique(np.concatenate([on_plane, ends.reshape(-1)]))
    apart = None  # edges on the plane: without vertices there, there is none
    if len(on_plane):
        pairs = np.concatenate([np.stack([e.start, e.end], axis=1) for e in joined])
        apart = np.searchsorted(vertices, pairs[~vertex_ids.is_crossing(pairs).any(axis=1)])
    positions = mesh.positions[vertices]
    # Welding within one step in every coordinate of positions scaled to each axis' own reach.
    low, high = column_ranges(positions) if len(positions) else (np.zeros(3), np.zeros(3))
    reach = WELD_ROUNDING * np.maximum(-low, high)  # the largest magnitude on each axis
    scaled = positions / np.where(reach > 0.0, reach, 1.0)
    classes = None if apart is None and _far_apart(scaled) else position_classes(scaled, 1.0, apart)
    if classes is None or np.array_equal(classes, np.arange(len(classes))):  # none welded to another (most cuts)
        for e in joined:  # so every vertex is its own node, and so is every crossing (of distinct edges)
            e.start_node, e.end_node = e.start, e.end
        return False
    position_of = vertices[classes]
    a, b = (position_of[np.searchsorted(vertices, ends[:, i])] for i in (0, 1))
    _, first, same_edge = np.unique(pair_keys(a, b, V), return_index=True, return_inverse=True)
    ids = np.concatenate([on_plane, vertex_ids.crossing(np.arange(len(crossings.edges)))])
    nodes = np.concatenate(
        [position_of[np.searchsorted(vertices, on_plane)], vertex_ids.crossing(first[same_edge.reshape(-1)])]
    )
    for e in joined:
        e.start_node, e.end_node = nodes[np.searchsorted(ids, e.start)], nodes[np.searchsorted(ids, e.end)]
    return True


# An oblique direction, so that distinct points of a symmetric mesh rarely tie along it, and the most two points
# within 1 of each other in every coordinate can lie apart along it (the sum of its components).
_SPREAD = np.array([1.0, 0.7548776662, 0.5698402910])
_SPREAD_REACH = 2.3247179572 * (1.0 + 1e-6)  # with room for the rounding of coordinates up to 2**21


def _far_apart(points: np.ndarray) -> bool:
    """Whether no two of `points` lie within 1 of each other in every coordinate (then none weld): sorted along
    `_SPREAD`, every two in a row are further apart than such points can be. A few calls where welding sorts and
    sweeps."""
    if len(points) < 2:
        return True
    ordered = points @ _SPREAD
    ordered.sort()
    return bool((ordered[1:] - ordered[:-1]).min() > _SPREAD_REACH)


def _contact(
    mesh: MeshData, on_plane_vertices: np.ndarray, on_plane: dict[int, OnPlaneEdges], crossings: Crossings
) -> Contact:
    if not len(on_plane_vertices):
        none = np.zeros(0, np.int64)
        return Contact(none, none, np.zeros(0, bool), none)
    side_max, side_min = crossings.edge_side_max, crossings.edge_side_min
    touching = ((side_max == 0) | (side_min == 0)).nonzero()[0]
    in_plane = touching[(side_max[touching] == 0) & (side_min[touching] == 0)]
    referenced = np.zeros(mesh.num_edges, dtype=bool)
    for edges in on_plane.values():
        referenced[edges.edge[edges.edge < mesh.num_edges]] = True
    in_an_edge = np.zeros(mesh.num_vertices, dtype=bool)
    in_an_edge[mesh.edges[touching].ravel()] = True
    return Contact(touching, in_plane, ~referenced[in_plane], on_plane_vertices[~in_an_edge[on_plane_vertices]])
