"""Split a mesh by a plane into two welded, capped halves that keep every attribute.

The work scales with what the plane touches: vertices, edges and faces are
classified in a few array passes, faces wholly on one side are copied in bulk,
and only the crossed faces and the cut's edges get individual attention.

Numbering used throughout: *extended vertices* are the V original vertices
followed by one new vertex per crossed edge; *extended edges* are the E
original edges, then each crossed edge's two halves, then the chords the plane
draws through crossed faces (see `face_split.piece_edge_ids`).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..mesh.mesh_data import MeshData, check_material_index, check_tolerance
from ..mesh.ragged import corners_of_faces, next_corner_of, next_corners, offsets_from_sizes, pair_keys
from ..mesh.transforms import at_unit_scale
from ..mesh.welding import position_classes
from .attribute_transfer import blend, defaults
from .cap import CapFaces, OnPlaneEdges, build_caps, mark_rims
from .face_split import CutContext, Pieces, piece_edge_ids, split_faces
from .nonplanar import Fans, faces_to_fan, fanned
from .plane_basis import plane_basis
from .plane_input import nearest_plane_point, positive_number, real_array, unit_normal

CAP_UV_MODES = ("BOUNDS", "WORLD")
KEEP_MODES = ("BOTH", "UPPER")
# Seam copies of a vertex are one position up to this fraction of the largest coordinate on each axis: 8 float32
# steps (per axis: a 5e-7 thick plate's faces are far apart for float32 on its thin axis).
WELD_ROUNDING = 2.0**-20


@dataclass
class SliceResult:
    """The two halves of a cut and what a caller needs to report about it.

    `upper` lies on the side the plane normal points to. When the plane misses
    the mesh, one half is the input mesh itself and the other is empty.
    Cap faces and the cut's boundary edges are given as indices into each half.
    """

    upper: MeshData
    lower: MeshData
    upper_cap_faces: np.ndarray
    lower_cap_faces: np.ndarray
    upper_cap_edges: np.ndarray
    lower_cap_edges: np.ndarray
    crossings: int = 0  # mesh edges the plane crossed
    cap_loops: int = 0  # closed loops of the cut that were capped (per half)
    open_chains: int = 0  # outlines left open and uncapped, in the half that has more of them
    upper_open_chains: int = 0  # outlines of the cut on each half that close into no loop (an open mesh)
    lower_open_chains: int = 0

    lower_built: bool = True  # False when the cut was asked for the upper half alone (`keep="UPPER"`)

    @property
    def missed(self) -> bool:
        return self.upper.is_empty() or (self.lower_built and self.lower.is_empty())


def slice_mesh(
    mesh: MeshData,
    plane_point,
    plane_normal,
    *,
    cap: bool = True,
    cap_material_index: int = 0,
    cap_uv: str = "BOUNDS",
    cap_uv_size: float = 1.0,
    uv_matrix=None,
    tolerance: float = 1e-6,
    cap_uv_maps: Iterable[str] | None = None,
    keep: str = "BOTH",
) -> SliceResult:
    """Split `mesh` by the plane through `plane_point` with normal `plane_normal`.

    The plane's point is first moved along the plane to the point nearest the
    mesh's centre, so a point given far along the plane cuts as precisely.

    Options:
    - `cap`: seal each half with faces on the plane.
    - `cap_material_index`: the `material_index` of cap faces.
    - `cap_uv`: `'BOUNDS'` scales the cap's bounding box into 0..1, its longer
      side filling it and its aspect ratio kept; `'WORLD'` gives `cap_uv_size`
      world units (mesh units without `uv_matrix`) per UV unit, so texel density
      matches across fragments of any size.
    - `cap_uv_maps`: the UV maps that get the cap projection (default: all).
      In the others each cap face is collapsed onto the UV of the side face at
      its first corner, so it covers no area and overlaps no island (a lightmap
      stays free of overlaps).
    - `uv_matrix`: a 4x4 mesh-to-world matrix; cap UVs are then projected in
      world space (the object's `matrix_world`), so fragments of one object, and
      of its fragments, share one projection and one texel density.
    - `keep`: `'UPPER'` builds the upper half alone (a Voronoi cell keeps one
      side of each cut): the lower half is then an empty mesh and
      `lower_built` is False; a miss still gives the mesh as one half.
    - `tolerance`: vertices closer to the plane than this fraction of the
      mesh's size count as on the plane and belong to both halves. Copies of
      a vertex (equal up to float32 rounding) are one point of the cap's
      outline, and so are crossings of copies of an edge (a mesh split at
      seams caps as its welded copy does).
    """
    point = real_array(plane_point, "plane_point", (3,), "3 finite numbers")
    normal = unit_normal(plane_normal)
    if not isinstance(cap_uv, str) or cap_uv not in CAP_UV_MODES:
        raise ValueError(f"cap_uv must be one of {CAP_UV_MODES}, got {cap_uv!r}")
    uv_size = positive_number(cap_uv_size, "cap_uv_size")
    what = "an invertible 4x4 matrix"
    matrix = np.eye(4) if uv_matrix is None else real_array(uv_matrix, "uv_matrix", (4, 4), what)
    if abs(np.linalg.det(matrix[:3, :3])) < 1e-30:
        raise ValueError(f"uv_matrix must be {what}")
    if keep not in KEEP_MODES:
        raise ValueError(f"keep must be one of {KEEP_MODES}, got {keep!r}")
    mesh.validate()
    return _slice_at_unit_scale(
        mesh,
        nearest_plane_point(mesh.positions, point, normal),
        normal,
        cap=cap,
        cap_material_index=cap_material_index,
        cap_uv=cap_uv,
        cap_uv_size=uv_size,
        uv_matrix=matrix,
        tolerance=tolerance,
        cap_uv_maps=cap_uv_maps,
        both=keep == "BOTH",
    )


@at_unit_scale  # a mesh far from unit size is cut at unit size, exactly
def _slice_at_unit_scale(
    mesh: MeshData,
    point: np.ndarray,
    normal: np.ndarray,
    *,
    cap: bool,
    cap_material_index: int,
    cap_uv: str,
    cap_uv_size: float,
    uv_matrix: np.ndarray,
    tolerance: float,
    cap_uv_maps: Iterable[str] | None,
    both: bool,
) -> SliceResult:
    """`slice_mesh` of checked arguments: a unit plane normal, a point near the mesh, a 4x4 `uv_matrix`."""
    tolerance = check_tolerance(tolerance)
    uv_maps = _projected_uv_maps(mesh, cap_uv_maps)
    # Normals go to world space by the inverse transpose.
    options = _CapOptions(
        cap,
        check_material_index(cap_material_index),
        cap_uv,
        float(cap_uv_size),
        uv_matrix,
        np.linalg.inv(uv_matrix[:3, :3]).T,
        uv_maps,
    )
    return _Cut(mesh, point, normal, tolerance).run(options, both)


@dataclass(frozen=True)
class _CapOptions:
    enabled: bool
    material_index: int
    uv_mode: str
    uv_size: float
    uv_matrix: np.ndarray
    uv_normal_matrix: np.ndarray
    uv_maps: frozenset  # UV maps that get the cap projection


class _Cut:
    def __init__(self, mesh: MeshData, point: np.ndarray, normal: np.ndarray, tolerance: float):
        self.mesh = mesh
        self.point = point
        self.normal = normal
        pos = mesh.positions
        self.V, self.E, self.F = mesh.num_vertices, mesh.num_edges, mesh.num_faces
        dist = pos @ normal - float(point @ normal) if self.V else np.zeros(0)
        self.snap_distance = tolerance * _size(pos, dist)
        snap = np.abs(dist) <= self.snap_distance
        dist[snap] = 0.0
        self.dist = dist
        self.side = np.sign(dist).astype(np.int8)
        self.face_sizes = np.diff(mesh.face_offsets)
        self.face_size = int(self.face_sizes[0]) if self.F and self.face_sizes.min() == self.face_sizes.max() else 0

    # -- the cut --------------------------------------------------------------

    def run(self, options: _CapOptions, both: bool = True) -> SliceResult:
        fmax, fmin = self._face_side_range()
        flat = (fmax == 0) & (fmin == 0)
        crossed = (fmax > 0) & (fmin < 0)
        if not crossed.any():
            missed = self._missed_unless_split(flat)
            if missed is not None:
                return missed
        elif self.face_size != 3:
            fan = faces_to_fan(self.mesh, self.side, np.flatnonzero(crossed), self.snap_distance)
            if len(fan):
                fmax, fmin = self._fan(Fans.of(self.mesh.face_offsets, fan), fmax, fmin)
                flat = (fmax == 0) & (fmin == 0)
                crossed = (fmax > 0) & (fmin < 0)
        split = self._split(fmax, fmin, flat, crossed)
        upper = self._assemble(1, split, options)
        lower = self._assemble(-1, split, options) if both else _Half(MeshData.empty(like=self.mesh), *_NO_CAPS)
        return SliceResult(
            upper.mesh,
            lower.mesh,
            upper.cap_faces,
            lower.cap_faces,
            upper.cap_edges,
            lower.cap_edges,
            crossings=split.K,
            cap_loops=max(upper.loops, lower.loops),
            open_chains=max(upper.open_chains, lower.open_chains),
            upper_open_chains=upper.open_chains,
            lower_open_chains=lower.open_chains,
            lower_built=both,
        )

    def _fan(self, fans: Fans, fmax: np.ndarray, fmin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cut the mesh with `fans` in place of their faces from here on; its faces' side ranges."""
        corner_side = self.side[self.mesh.corner_verts[fans.corner_sources]].reshape(-1, 3)
        self.mesh = fanned(self.mesh, fans)
        self.E, self.F = self.mesh.num_edges, self.mesh.num_faces
        self.face_sizes = np.diff(self.mesh.face_offsets)
        self.face_size = 0
        return fans.face_values(fmax, corner_side.max(axis=1)), fans.face_values(fmin, corner_side.min(axis=1))

    def _split(self, fmax: np.ndarray, fmin: np.ndarray, flat: np.ndarray, crossed: np.ndarray) -> _Split:
        """What both halves read, worked out once: the crossed edges, the split's view of the mesh,
        the faces' pieces and what touches the plane."""
        mesh, fo = self.mesh, self.mesh.face_offsets
        crossings = self._crossings()
        ctx = CutContext(
            mesh.corner_verts,
            mesh.corner_edges,
            fo,
            functools.partial(next_corner_of, fo),
            self.side,
            crossings.rank,
            mesh.positions,
            crossings.positions,
            self.normal,
        )
        flat_lower = self._flat_faces_to_lower(flat)
        whole = {
            1: ((fmin >= 0) & (fmax > 0)) | (flat & ~flat_lower),
            -1: ((fmax <= 0) & (fmin < 0)) | (flat & flat_lower),
        }
        pieces = split_faces(ctx, np.flatnonzero(crossed))
        piece_edges, chord_verts, piece_verts = piece_edge_ids(ctx, pieces, mesh.edges)
        touching = np.flatnonzero(~crossed & ((fmin == 0) | (fmax == 0)))
        on_plane = {
            h: self._on_plane_edges(h, whole[h], touching, pieces, piece_edges, piece_verts, ctx) for h in (1, -1)
        }
        self._weld_on_plane_vertices(list(on_plane.values()), crossings)
        mark_rims(list(on_plane.values()))
        contact = self._contact(on_plane, crossings)
        return _Split(crossings, ctx, whole, pieces, piece_edges, piece_verts, chord_verts, on_plane, contact)

    def _crossings(self) -> _Crossings:
        edges = self.mesh.edges
        edge_side = self.side.take(edges, mode="clip")  # validated indices: skip the bounds check
        side_max = np.maximum(edge_side[:, 0], edge_side[:, 1])
        side_min = np.minimum(edge_side[:, 0], edge_side[:, 1])
        ids = np.flatnonzero((side_max > 0) & (side_min < 0))
        rank = np.full(self.E, -1, dtype=np.int64)
        rank[ids] = np.arange(len(ids))
        ea, eb = edges[ids, 0], edges[ids, 1]
        t = self.dist[ea] / (self.dist[ea] - self.dist[eb])
        pa = self.mesh.positions[ea].astype(np.float64)
        return _Crossings(ids, t, pa + t[:, None] * (self.mesh.positions[eb] - pa), rank, side_max, side_min)

    def _contact(self, on_plane: dict[int, OnPlaneEdges], crossings: _Crossings) -> _Contact:
        """Edges and vertices touching the plane: few, so the halves only look at them by index."""
        side_max, side_min = crossings.edge_side_max, crossings.edge_side_min
        touching = np.flatnonzero((side_max == 0) | (side_min == 0))
        in_plane = touching[(side_max[touching] == 0) & (side_min[touching] == 0)]
        referenced = np.zeros(self.E, dtype=bool)
        for edges in on_plane.values():
            referenced[edges.edge[edges.edge < self.E]] = True
        on_plane_vertices = np.flatnonzero(self.side == 0)
        in_an_edge = np.zeros(self.V, dtype=bool)
        in_an_edge[self.mesh.edges[touching].ravel()] = True
        return _Contact(touching, in_plane, ~referenced[in_plane], on_plane_vertices[~in_an_edge[on_plane_vertices]])

    def _weld_on_plane_vertices(self, joined: list[OnPlaneEdges], crossings: _Crossings) -> None:
        """Give every vertex on the plane a node: one per point of the cut's outline.

        Seam copies meet only by position, so the mesh's own vertices that matter (those on the plane, and the
        ends of the crossed edges) are welded by position, within float32 rounding; a vertex on the plane takes
        its position's node, a crossing its edge's pair of positions. Crossings of two distinct edges stay
        apart however close they are (the tiny loop round a vertex just off the plane keeps its shape), and so
        do the ends of an edge on the plane however short it is: they are joined already.
        """
        V = self.V
        on_plane = np.flatnonzero(self.side == 0)
        ends = self.mesh.edges[crossings.edges].astype(np.int64)
        vertices = np.unique(np.concatenate([on_plane, ends.reshape(-1)]))
        pairs = np.concatenate([np.stack([e.start, e.end], axis=1) for e in joined])
        apart = np.searchsorted(vertices, pairs[(pairs < V).all(axis=1)])
        positions = self.mesh.positions[vertices]
        # Welding within one step in every coordinate of positions scaled to each axis' own reach.
        reach = WELD_ROUNDING * np.abs(positions).max(axis=0, initial=0.0)
        scaled = positions / np.where(reach > 0.0, reach, 1.0)
        position_of = vertices[position_classes(scaled, 1.0, apart)]
        a, b = (position_of[np.searchsorted(vertices, ends[:, i])] for i in (0, 1))
        _, first, same_edge = np.unique(pair_keys(a, b, V), return_index=True, return_inverse=True)
        ids = np.concatenate([on_plane, V + np.arange(len(crossings.edges))])
        nodes = np.concatenate([position_of[np.searchsorted(vertices, on_plane)], V + first[same_edge.reshape(-1)]])
        for e in joined:
            e.start_node, e.end_node = nodes[np.searchsorted(ids, e.start)], nodes[np.searchsorted(ids, e.end)]

    def _face_side_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Highest and lowest vertex side of every face."""
        mesh = self.mesh
        if not self.F:
            return np.zeros(0, np.int8), np.zeros(0, np.int8)
        corner_side = self.side.take(mesh.corner_verts, mode="clip")  # validated indices: skip the bounds check
        if self.face_size:
            # All faces the same size (a triangulated or all-quad mesh): columns beat reduceat.
            grid = corner_side.reshape(-1, self.face_size)
            hi, lo = grid[:, 0].copy(), grid[:, 0].copy()
            for k in range(1, self.face_size):
                np.maximum(hi, grid[:, k], out=hi)
                np.minimum(lo, grid[:, k], out=lo)
            return hi, lo
        starts = mesh.face_offsets[:-1]
        return np.maximum.reduceat(corner_side, starts), np.minimum.reduceat(corner_side, starts)

    def _whole_face_offsets(self, face_mask: np.ndarray) -> np.ndarray:
        """Face offsets of the faces kept whole, in order."""
        if self.face_size:
            return np.arange(0, (np.count_nonzero(face_mask) + 1) * self.face_size, self.face_size, dtype=np.int32)
        return offsets_from_sizes(self.face_sizes[face_mask]).astype(np.int32)

    def _corner_mask(self, face_mask: np.ndarray) -> np.ndarray:
        return np.repeat(face_mask, self.face_size or self.face_sizes)

    def _missed_unless_split(self, flat: np.ndarray) -> SliceResult | None:
        """With no face crossed, the cut misses when every face goes to one half and no vertex lies beyond
        the plane on the other side: a face lying in the plane goes to the half it faces away from."""
        side = self.side
        above, below = bool(side.max(initial=0) > 0), bool(side.min(initial=0) < 0)
        if above and below:
            return None
        to_lower = self._flat_faces_to_lower(flat)[flat]
        if not above and to_lower.all():
            return self._missed(positive=False)
        if not below and not to_lower.any():
            return self._missed(positive=True)
        return None

    def _missed(self, positive: bool) -> SliceResult:
        empty = MeshData.empty(like=self.mesh)
        none = np.zeros(0, np.int64)
        upper, lower = (self.mesh, empty) if positive else (empty, self.mesh)
        return SliceResult(upper, lower, none, none, none, none)

    def _flat_faces_to_lower(self, flat: np.ndarray) -> np.ndarray:
        """Faces lying in the plane bound the half they face away from: one facing +normal tops the lower half."""
        result = np.zeros(self.F, dtype=bool)
        faces = np.flatnonzero(flat)
        if not len(faces):
            return result
        corners, face_of, _ = corners_of_faces(self.mesh.face_offsets, faces)
        p = self.mesh.positions[self.mesh.corner_verts[corners]].astype(np.float64)
        q = self.mesh.positions[self.mesh.corner_verts[next_corner_of(self.mesh.face_offsets, corners, faces[face_of])]]
        area_vectors = np.zeros((len(faces), 3))
        np.add.at(area_vectors, face_of, np.cross(p, q))
        result[faces] = area_vectors @ self.normal >= 0
        return result

    def _on_plane_edges(
        self, h, whole_mask, touching, pieces: Pieces, piece_edges, piece_verts, ctx: CutContext
    ) -> OnPlaneEdges:
        """The half's directed edges that lie on the plane: the candidates for its cap boundary."""
        mesh, side, V = self.mesh, self.side, self.V
        faces = touching[whole_mask[touching]]
        corners, face_of, _ = corners_of_faces(mesh.face_offsets, faces)
        nxt = ctx.next_corner(corners, faces[face_of])
        a, b = mesh.corner_verts[corners], mesh.corner_verts[nxt]
        flat_edge = (side[a] == 0) & (side[b] == 0)

        keep = pieces.side == h
        element_mask = np.repeat(keep, np.diff(pieces.offsets))
        succ = next_corners(pieces.offsets)
        on_plane_vertex = (piece_verts >= V) | (side[np.minimum(piece_verts, max(V - 1, 0))] == 0)
        along = element_mask & on_plane_vertex & on_plane_vertex[succ]
        start = np.concatenate([a[flat_edge], piece_verts[along]]).astype(np.int64)
        end = np.concatenate([b[flat_edge], piece_verts[succ[along]]]).astype(np.int64)
        return OnPlaneEdges(
            start=start,
            end=end,
            edge=np.concatenate([mesh.corner_edges[corners[flat_edge]], piece_edges[along]]).astype(np.int64),
            end_corner=np.concatenate([nxt[flat_edge], pieces.corner[succ[along]]]).astype(np.int64),
            end_crossing=np.concatenate([np.zeros(int(flat_edge.sum()), bool), pieces.crossing[succ[along]]]),
            start_node=start,  # until welded
            end_node=end,
        )

    def _extended_positions(self, ids: np.ndarray, split: _Split) -> np.ndarray:
        ids = np.asarray(ids, dtype=np.int64)
        out = np.empty((len(ids), 3))
        orig = ids < self.V
        out[orig] = self.mesh.positions[ids[orig]]
        out[~orig] = split.crossings.positions[ids[~orig] - self.V]
        return out

    def _cap_xy(self, split: _Split):
        """Vertices' coordinates in the frame of the upper cap (seen from below the plane)."""
        e1, e2 = plane_basis(-self.normal)

        def xy(ids):
            p = self._extended_positions(ids, split) - self.point
            return np.stack([p @ e1, p @ e2], axis=1)

        return xy

    # -- building one half ------------------------------------------------------

    def _assemble(self, h: int, split: _Split, options: _CapOptions) -> _Half:
        """One half: its kept whole faces first, then the pieces on its side, then its caps.

        Both halves fill their caps in the upper cap's frame, so both get the same faces."""
        mesh, V, K = self.mesh, self.V, split.K
        face_mask, pieces, piece_verts = split.whole[h], split.pieces, split.piece_verts
        caps = build_caps(split.on_plane[h], self._cap_xy(split), seen_from_behind=h < 0) if options.enabled else None
        kept = self._kept(h, split)
        cap_faces = caps if caps is not None and caps.count else None
        n_new = len(cap_faces.new_edges) if cap_faces else 0
        cap_edges_out = np.zeros(0, np.int32)
        cap_verts_out = np.zeros(0, np.int32)
        if cap_faces:
            ce = cap_faces.edges
            cap_edges_out = np.where(ce >= 0, kept.edge_map[np.maximum(ce, 0)], kept.edge_count + (-1 - ce)).astype(
                np.int32
            )
            cap_verts_out = kept.vertex_map[cap_faces.vertices]
        corner_mask = self._corner_mask(face_mask)
        half_pieces = pieces.select(h)
        offsets = self._whole_face_offsets(face_mask)
        new_sizes = np.concatenate(
            [np.diff(half_pieces.offsets), np.diff(cap_faces.offsets) if cap_faces else np.zeros(0, np.int64)]
        )
        offsets = np.concatenate([offsets, offsets[-1] + offsets_from_sizes(new_sizes)[1:]])
        corner_verts = _mapped(
            kept.vertex_map, [mesh.corner_verts[corner_mask], piece_verts[kept.piece_elements]], cap_verts_out
        )
        corner_edges = _mapped(kept.edge_map, [mesh.corner_edges[corner_mask], kept.piece_edges], cap_edges_out)

        positions = np.concatenate(
            [_rows(mesh.positions, kept.vertices[:V]), split.crossings.positions.astype(mesh.positions.dtype)]
        )
        ea, eb = mesh.edges[split.crossings.edges, 0], mesh.edges[split.crossings.edges, 1]
        r = np.arange(K)
        new_edges = [_rows(mesh.edges, kept.edges)]
        if K:
            new_edges += [np.stack([ea, V + r], 1)[kept.first_halves], np.stack([V + r, eb], 1)[kept.second_halves]]
        new_edges.append(split.chord_verts[kept.chords])
        if cap_faces is not None and n_new:
            new_edges.append(cap_faces.new_edges)
        edge_verts = _mapped(kept.vertex_map, new_edges)

        out = MeshData(positions, corner_verts, offsets, edge_verts, corner_edges, trusted=True)
        self._carry_attributes(out, h, split, kept, corner_mask, half_pieces, cap_faces, options)
        n_cap = cap_faces.count if cap_faces else 0
        cap_face_ids = np.arange(out.num_faces - n_cap, out.num_faces, dtype=np.int64)
        boundary = (
            np.concatenate([kept.edge_map[cap_faces.boundary_edges], kept.edge_count + cap_faces.boundary_new_edges])
            if cap_faces
            else np.zeros(0, np.int64)
        )
        return _Half(
            out,
            cap_face_ids,
            boundary.astype(np.int64),
            caps.loops if caps is not None else 0,
            caps.open_chains if caps is not None else 0,
        )

    def _kept(self, h: int, split: _Split) -> _Kept:
        """Which extended edges and vertices half `h` keeps, and their numbers in it."""
        side, V, E, K = self.side, self.V, self.E, split.K
        crossings, contact, pieces = split.crossings, split.contact, split.pieces
        smax, smin = crossings.edge_side_max, crossings.edge_side_min
        in_plane = contact.in_plane_edges
        edges = self.mesh.edges
        # Edges on its side, and of the edges lying in the plane those its faces use
        # (or none does: loose ones go to both).
        edge_in = smin >= 0 if h > 0 else smax <= 0
        used_here = np.zeros(E, dtype=bool)
        ids = split.on_plane[h].edge
        used_here[ids[ids < E]] = True
        edge_in[in_plane] = used_here[in_plane] | contact.loose_in_plane
        first_half_in = side[edges[crossings.edges, 0]] == h
        second_half_in = side[edges[crossings.edges, 1]] == h
        piece_elements = np.repeat(pieces.side == h, np.diff(pieces.offsets))
        chord_in = np.zeros(len(split.chord_verts), dtype=bool)
        pe = split.piece_edges[piece_elements]
        chord_in[pe[pe >= E + 2 * K] - (E + 2 * K)] = True
        ext_edge_in = np.concatenate([edge_in, first_half_in, second_half_in, chord_in])

        vert_in = np.ones(V + K, dtype=bool)
        vert_in[:V] = side == h
        touching = contact.touching_edges
        vert_in[edges[touching[edge_in[touching]]].ravel()] = True
        vert_in[split.chord_verts[chord_in].ravel()] = True
        vert_in[contact.loose_vertices] = True  # in no edge: they go to both halves
        return _Kept(
            edge_in,
            first_half_in,
            second_half_in,
            chord_in,
            vert_in,
            _ranks(vert_in),
            _ranks(ext_edge_in),
            int(np.count_nonzero(ext_edge_in)),
            piece_elements,
            pe,
        )

    def _carry_attributes(
        self,
        out: MeshData,
        h: int,
        split: _Split,
        kept: _Kept,
        corner_mask,
        half_pieces: Pieces,
        cap_faces: CapFaces | None,
        options: _CapOptions,
    ) -> None:
        """Every attribute of the input onto half `out`, domain by domain, in the order its elements were made."""
        mesh, V, face_mask = self.mesh, self.V, split.whole[h]
        cut_ids = split.crossings.edges
        ea, eb = mesh.edges[cut_ids, 0], mesh.edges[cut_ids, 1]
        n_cap = cap_faces.count if cap_faces else 0
        n_new = len(cap_faces.new_edges) if cap_faces else 0
        uv_cache: dict = {}  # every UV map gets the same cap projection
        piece_faces = np.repeat(half_pieces.face, np.diff(half_pieces.offsets))
        piece_elements = self._elements(split.ctx, half_pieces.corner, half_pieces.crossing, piece_faces)
        cap_elements = (
            self._elements(split.ctx, cap_faces.source_corner, cap_faces.source_crossing) if cap_faces else None
        )
        for name, attr in mesh.attributes.items():
            if attr.domain == "POINT":
                data = np.concatenate([_rows(attr.data, kept.vertices[:V]), blend(attr, ea, eb, split.crossings.t)])
            elif attr.domain == "EDGE":
                data = np.concatenate(
                    [
                        _rows(attr.data, kept.edges),
                        attr.data[cut_ids[kept.first_halves]],
                        attr.data[cut_ids[kept.second_halves]],
                        defaults(attr, int(kept.chords.sum()) + n_new),
                    ]
                )
            elif attr.domain == "FACE":
                data = np.concatenate([_rows(attr.data, face_mask), attr.data[half_pieces.face], defaults(attr, n_cap)])
                if name == "material_index":
                    data[len(data) - n_cap :] = options.material_index
            else:
                cap_values = (
                    self._cap_corner_values(name, attr, cap_faces, h, split, options, uv_cache, cap_elements)
                    if cap_faces and cap_elements is not None
                    else defaults(attr, 0)
                )
                data = np.concatenate(
                    [_rows(attr.data, corner_mask), self._element_values(attr, piece_elements), cap_values]
                )
            out.attributes[name] = attr.with_data(data)
        if n_cap and "material_index" not in mesh.attributes and options.material_index:
            material = np.zeros(out.num_faces, dtype=np.int32)
            material[out.num_faces - n_cap :] = options.material_index
            out.add_attribute("material_index", "FACE", material, "INT")

    def _elements(
        self, ctx: CutContext, corner: np.ndarray, crossing: np.ndarray, faces: np.ndarray | None = None
    ) -> _Elements:
        """What blending corner attributes at these elements needs, worked out once for all attributes."""
        c = corner[crossing]
        nxt = ctx.next_corner(c, None if faces is None else faces[crossing])
        da, db = self.dist[self.mesh.corner_verts[c]], self.dist[self.mesh.corner_verts[nxt]]
        return _Elements(corner, crossing, c, nxt, da / (da - db))

    @staticmethod
    def _element_values(attr, elements: _Elements) -> np.ndarray:
        """Corner attribute values at elements: crossings blend the two corners of their edge."""
        values = attr.data[elements.corner]
        if len(elements.crossing_corner):
            values[elements.crossing] = blend(attr, elements.crossing_corner, elements.next_corner, elements.t)
        return values

    def _cap_corner_values(
        self,
        name: str,
        attr,
        caps: CapFaces,
        h: int,
        split: _Split,
        options: _CapOptions,
        uv_cache: dict,
        cap_elements: _Elements,
    ) -> np.ndarray:
        cap_normal = -h * self.normal
        if attr.is_uv_map and name in options.uv_maps:
            if "uv" not in uv_cache:
                uv_cache["uv"] = self._cap_uvs(caps.vertices, cap_normal, split, options)
            return uv_cache["uv"].astype(attr.data.dtype)
        if attr.is_uv_map:
            # Each face collapses onto one point of the side's UVs: no area, so no overlap.
            first_corners = np.repeat(caps.offsets[:-1], np.diff(caps.offsets))
            return self._element_values(attr, cap_elements)[first_corners]
        if attr.is_normal:
            return np.broadcast_to(cap_normal, (len(caps.vertices), 3)).astype(attr.data.dtype)
        # Anything else (colours, generic values) continues from the side face at that vertex.
        return self._element_values(attr, cap_elements)

    def _cap_uvs(self, vertices, cap_normal, split: _Split, options: _CapOptions) -> np.ndarray:
        """Planar projection of the cap in world space, in the frame of its world normal."""
        m = options.uv_matrix
        p = self._extended_positions(vertices, split) @ m[:3, :3].T + m[:3, 3]
        world_normal = options.uv_normal_matrix @ cap_normal
        e1, e2 = plane_basis(world_normal / np.linalg.norm(world_normal))
        uv = np.stack([p @ e1, p @ e2], axis=1) / options.uv_size
        if options.uv_mode == "BOUNDS":
            lo = uv.min(axis=0)
            extent = float((uv.max(axis=0) - lo).max())
            uv = (uv - lo) / (extent if extent > 0 else 1.0)
        return uv


def _projected_uv_maps(mesh: MeshData, names: Iterable[str] | None) -> frozenset:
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


def _mapped(table: np.ndarray, parts: list, tail: np.ndarray | None = None) -> np.ndarray:
    """`table[part]` of each part laid end to end (then `tail` as it is), with no copy in between."""
    shape = parts[0].shape[1:]
    total = sum(len(part) for part in parts) + (0 if tail is None else len(tail))
    out = np.empty((total,) + shape, dtype=table.dtype)
    start = 0
    for part in parts:
        # The indices are valid by construction; "clip" skips numpy's bounds check, which halves the time.
        np.take(table, part, out=out[start : start + len(part)], mode="clip")
        start += len(part)
    if tail is not None:
        out[start:] = tail.reshape((-1,) + shape)
    return out


def _ranks(mask: np.ndarray) -> np.ndarray:
    """Each kept element's index among the kept ones; entries of dropped ones are undefined.

    Scattering a range onto the kept indices is several times faster than a
    cumulative sum over the whole mask.
    """
    kept = np.flatnonzero(mask)
    ranks = np.empty(len(mask), dtype=np.int32)
    ranks[kept] = np.arange(len(kept), dtype=np.int32)
    return ranks


def _rows(data: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The rows of `data` where `mask` is set.

    numpy selects single values by mask far faster than rows, so rows of 4 or
    8 bytes (UVs, edges) are selected as one integer each.
    """
    if data.ndim == 2 and data.flags.c_contiguous and data.itemsize * data.shape[1] in (4, 8):
        as_int = data.view(np.int32 if data.itemsize * data.shape[1] == 4 else np.int64).reshape(-1)
        return as_int[mask].view(data.dtype).reshape(-1, data.shape[1])
    return data[mask] if data.ndim == 1 else np.compress(mask, data, axis=0)


def _size(positions: np.ndarray, dist: np.ndarray) -> float:
    """The mesh's extent along the normal, which snapping is relative to; for a mesh lying in the
    plane, its largest coordinate range. (Whole columns of a (V, 3) array reduce slowly.)"""
    if not len(dist):
        return 1e-30
    extent = float(np.ptp(dist))
    if extent <= 0.0:
        extent = float(np.ptp(positions))
    return max(extent, 1e-30)


@dataclass(frozen=True)
class _Crossings:
    """The mesh edges the plane crosses, and where."""

    edges: np.ndarray  # ids of the crossed edges; crossing k is extended vertex V + k
    t: np.ndarray  # where along each, from its first vertex
    positions: np.ndarray  # (K, 3) float64
    rank: np.ndarray  # per mesh edge: its index among the crossed ones, or -1
    edge_side_max: np.ndarray  # per mesh edge: the higher and lower side of its two vertices
    edge_side_min: np.ndarray


@dataclass(frozen=True)
class _Split:
    """How one cut divides the mesh, worked out once and read by both halves."""

    crossings: _Crossings
    ctx: CutContext
    whole: dict[int, np.ndarray]  # per half (1, -1): the faces it keeps whole
    pieces: Pieces  # the crossed faces' pieces, of both halves
    piece_edges: np.ndarray  # extended edge from each piece element to the next
    piece_verts: np.ndarray  # extended vertex of each piece element
    chord_verts: np.ndarray  # (chords, 2): the extended vertices each chord joins
    on_plane: dict[int, OnPlaneEdges]  # per half: its directed edges on the plane, welded into nodes
    contact: _Contact

    @property
    def K(self) -> int:
        """How many edges the plane crosses: crossing k is extended vertex V + k."""
        return len(self.crossings.edges)


@dataclass(frozen=True)
class _Contact:
    touching_edges: np.ndarray  # mesh edges with a vertex on the plane
    in_plane_edges: np.ndarray  # mesh edges with both
    loose_in_plane: np.ndarray  # per in-plane edge: no face of either half uses it (it goes to both)
    loose_vertices: np.ndarray  # vertices on the plane in no edge (they go to both halves)


@dataclass(frozen=True)
class _Kept:
    """What one half keeps of the extended edges and vertices (masks), and their numbers in it."""

    edges: np.ndarray  # per mesh edge
    first_halves: np.ndarray  # per crossed edge: its half at its first vertex, and at its second
    second_halves: np.ndarray
    chords: np.ndarray  # per chord
    vertices: np.ndarray  # per extended vertex
    vertex_map: np.ndarray  # extended vertex -> vertex of the half
    edge_map: np.ndarray  # extended edge -> edge of the half
    edge_count: int  # extended edges kept; new cap edges follow them
    piece_elements: np.ndarray  # per piece element: in a piece of this half
    piece_edges: np.ndarray  # extended edge from each of those elements to the next


@dataclass(frozen=True)
class _Half:
    mesh: MeshData
    cap_faces: np.ndarray
    cap_edges: np.ndarray
    loops: int
    open_chains: int


_NO_CAPS = (np.zeros(0, np.int64), np.zeros(0, np.int64), 0, 0)


@dataclass(frozen=True)
class _Elements:
    corner: np.ndarray
    crossing: np.ndarray
    crossing_corner: np.ndarray  # corners whose edge the crossing elements lie on
    next_corner: np.ndarray  # the other corner of that edge
    t: np.ndarray  # where along the edge, from `crossing_corner`
