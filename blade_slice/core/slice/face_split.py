"""Splitting the faces a plane crosses into pieces on each side.

A piece corner is an *element* of its source face: either an original corner
`c` (`crossing=False`), or the point where the plane crosses the edge that
leaves corner `c` (`crossing=True`). Elements say everything the rest of the
slicer needs: which vertex a piece corner uses, how to interpolate its corner
attributes, and which edge joins it to the next corner.

Most crossed faces are crossed exactly twice, so each gives one piece per side
in ring order; they are split together with array operations. Faces the plane
crosses more often (concave n-gons) or along one of their own edges go through
a general per-face split that follows the chords of the plane through the
face, so a concave face gives as many pieces as it really falls into.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..mesh.ragged import corners_of_faces, next_corners, offsets_from_sizes, pair_keys, pairs_of_keys
from .extended_ids import ExtendedEdges, ExtendedVertices
from .gather import columns, unique_inverse
from .loops import split_at_repeats, trace_loops, winding_numbers
from .plane_basis import plane_basis


@dataclass
class Pieces:
    """Face pieces as flat arrays of elements; piece k is `offsets[k]:offsets[k+1]`."""

    corner: np.ndarray  # source corner of each element (int64)
    crossing: np.ndarray  # element is the crossing on that corner's edge (bool)
    offsets: np.ndarray  # (P+1,)
    face: np.ndarray  # source face of each piece
    side: np.ndarray  # +1 upper, -1 lower, per piece
    # When the upper pieces come first and the lower ones after them (no face needed the general split): how
    # many upper pieces there are. A side's pieces are then a run of them, read as views.
    upper_count: int | None = None
    # Every piece is of a face crossed twice with no corner on the plane (`_split_off_plane`): a run of corners
    # on one side, the crossing on the last one's edge, the chord to the other crossing, and back.
    off_plane: bool = False

    @property
    def count(self) -> int:
        return len(self.face)

    @property
    def sizes(self) -> np.ndarray:
        """Elements per piece."""
        return self.offsets[1:] - self.offsets[:-1]

    def elements_of(self, side: int) -> slice | np.ndarray:
        """The elements of the pieces on `side`: a slice where they are a run, else a mask."""
        if self.upper_count is None:
            return (self.side == side).repeat(self.sizes)
        at = int(self.offsets[self.upper_count])
        return slice(0, at) if side > 0 else slice(at, len(self.corner))

    def select(self, side: int) -> Pieces:
        if self.upper_count is not None:
            run = slice(0, self.upper_count) if side > 0 else slice(self.upper_count, self.count)
            elements = self.elements_of(side)
            offsets = self.offsets[run.start : run.stop + 1]
            return Pieces(
                self.corner[elements],
                self.crossing[elements],
                offsets - offsets[0] if run.start else offsets,
                self.face[run],
                self.side[run],
                self.upper_count if side > 0 else 0,
            )
        keep = self.side == side
        sizes = self.sizes
        element_mask = keep.repeat(sizes)
        sizes = sizes[keep]
        offsets = offsets_from_sizes(sizes)
        return Pieces(self.corner[element_mask], self.crossing[element_mask], offsets, self.face[keep], self.side[keep])


@dataclass
class CutContext:
    """What the face split needs to know about the mesh and the plane."""

    corner_verts: np.ndarray
    corner_edges: np.ndarray
    face_offsets: np.ndarray
    next_corner: Callable[[np.ndarray, np.ndarray | None], np.ndarray]  # corner -> next corner in its face
    side: np.ndarray  # per vertex: -1, 0, +1
    cut_rank: Callable[[np.ndarray], np.ndarray]  # edges -> their index among the crossed edges, or -1
    positions: np.ndarray  # (V,3) float64
    crossing_positions: np.ndarray  # (K,3) float64
    normal: np.ndarray  # unit plane normal

    def element_positions(self, corner: np.ndarray, crossing: np.ndarray) -> np.ndarray:
        pts = self.positions[self.corner_verts[corner]]
        pts[crossing] = self.crossing_positions[self.cut_rank(self.corner_edges[corner[crossing]])]
        return pts


def split_faces(ctx: CutContext, faces: np.ndarray, sides: tuple[int, ...] = (1, -1)) -> Pieces:
    """Split the given crossed faces into pieces on each side of the plane; of the faces crossed twice, only
    the pieces on `sides`."""
    corner, face_of, local_offsets = corners_of_faces(ctx.face_offsets, faces)
    sizes = local_offsets[1:] - local_offsets[:-1]
    s = ctx.side[ctx.corner_verts[corner]]
    crossed = ctx.cut_rank(ctx.corner_edges[corner]) >= 0

    off_plane = bool(s.all())
    if off_plane:  # no corner on the plane (the usual cut): its nearest non-zero sides are its own
        simple, prev_sign, next_sign = simple_off_plane(s, local_offsets, sizes), s, s
        if len(faces) and simple.all():
            return _split_off_plane(faces, corner, face_of, s, crossed, sizes, sides)
    else:
        simple, prev_sign, next_sign = simple_faces(s, face_of, local_offsets, sizes)
    fast = _split_simple(faces, corner, face_of, s, crossed, simple, prev_sign, next_sign, sides, off_plane)
    general = [
        _split_general(ctx, corner[local_offsets[i] : local_offsets[i + 1]], faces[i])
        for i in (~simple).nonzero()[0].tolist()
    ]
    return _concatenate([fast] + general) if general else fast


def simple_off_plane(s: np.ndarray, local_offsets: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """`simple_faces` of faces with no corner on the plane (`s` has no 0), in fewer passes: such a face is
    simple when its sides change sign exactly twice around it, as every crossed triangle's do."""
    if (sizes == 3).all():
        return np.ones(len(sizes), dtype=bool)
    changes = s != s[next_corners(local_offsets)]
    return np.add.reduceat(changes.astype(np.int64), local_offsets[:-1]) == 2


def simple_faces(
    s: np.ndarray, face_of: np.ndarray, local_offsets: np.ndarray, sizes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which faces the plane crosses exactly twice, and each corner's nearest non-zero sides.

    A face is simple when its non-zero sides change sign exactly twice around
    it, with at most one on-plane vertex at each change and none elsewhere;
    then the chord between the two changes lies inside the face, even for a
    concave face. (An on-plane vertex between corners on the same side is a
    concave corner or edge touching the plane, which the chord may pass through.)
    """
    n_faces = len(sizes)
    total = len(s)
    nz = s != 0
    nz_pos = nz.nonzero()[0]
    nz_face = face_of[nz_pos]
    nz_count = np.bincount(nz_face, minlength=n_faces)
    nz_offsets = offsets_from_sizes(nz_count)
    nxt = next_corners(nz_offsets)
    change = s[nz_pos] != s[nz_pos[nxt]]
    local = nz_pos - local_offsets[nz_face]
    gap = (local[nxt] - local - 1) % sizes[nz_face]
    changes = np.bincount(nz_face, weights=change, minlength=n_faces)
    wide = np.bincount(nz_face, weights=change & (gap >= 2), minlength=n_faces)
    touching = np.bincount(nz_face, weights=~change & (gap >= 1), minlength=n_faces)
    simple = (changes == 2) & (wide == 0) & (touching == 0)

    # Nearest non-zero corner before and after each corner, cyclic in its face.
    idx = np.arange(total)
    before = np.maximum.accumulate(np.where(nz, idx, -1))
    wrap = before < local_offsets[face_of]
    before[wrap] = nz_pos[nz_offsets[face_of[wrap] + 1] - 1]
    after = np.minimum.accumulate(np.where(nz, idx, total)[::-1])[::-1]
    wrap = after >= local_offsets[face_of + 1]
    after[wrap] = nz_pos[nz_offsets[face_of[wrap]]]
    return simple, s[before], s[after]


def _split_simple(
    faces: np.ndarray,
    corner: np.ndarray,
    face_of: np.ndarray,
    s: np.ndarray,
    crossed: np.ndarray,
    simple: np.ndarray,
    prev_sign: np.ndarray,
    next_sign: np.ndarray,
    sides: tuple[int, ...],
    off_plane: bool,
) -> Pieces:
    """The pieces of the `simple` faces, upper first; `off_plane`: no corner lies on the plane."""
    if not simple.all():
        keep = simple[face_of]
        corner, face_of, s, crossed = corner[keep], face_of[keep], s[keep], crossed[keep]
        prev_sign, next_sign = prev_sign[keep], next_sign[keep]
    # The ring: every corner, followed by the crossing on its edge if it has one.
    counts = 1 + crossed
    ring_len = int(counts.sum())
    orig_at = offsets_from_sizes(counts)[:-1]
    ring_corner = corner.repeat(counts)
    ring_face = face_of.repeat(counts)
    ring_crossing = np.ones(ring_len, dtype=bool)
    ring_crossing[orig_at] = False
    pieces = []
    for sign in sides:
        member = np.ones(ring_len, dtype=bool)
        member[orig_at] = s == sign
        if not off_plane:
            member[orig_at] |= (s == 0) & ((prev_sign == sign) | (next_sign == sign))
        piece_face = ring_face[member]
        counts_per_face = np.bincount(piece_face, minlength=len(faces))[simple]
        pieces.append(
            Pieces(
                ring_corner[member],
                ring_crossing[member],
                offsets_from_sizes(counts_per_face),
                faces[simple],
                np.full(len(counts_per_face), sign, dtype=np.int8),
            )
        )
    joined = _concatenate(pieces)
    joined.upper_count = pieces[0].count if sides[0] > 0 else None
    return joined


def _split_off_plane(
    faces: np.ndarray,
    corner: np.ndarray,
    face_of: np.ndarray,
    s: np.ndarray,
    crossed: np.ndarray,
    sizes: np.ndarray,
    sides: tuple[int, ...],
) -> Pieces:
    """`_split_simple` of faces that are all simple with no corner on the plane, built joined: each face has
    one piece on each side, its corners on that side and both crossings, in ring order (upper pieces first)."""
    counts = 1 + crossed
    orig_at = np.zeros(len(counts), dtype=np.int64)
    counts[:-1].cumsum(out=orig_at[1:])
    ring_len = int(orig_at[-1] + counts[-1])
    ring_crossing = np.ones(ring_len, dtype=bool)
    ring_crossing[orig_at] = False
    above = s > 0
    members = []
    for sign in sides:
        member = np.ones(ring_len, dtype=bool)
        member[orig_at] = above if sign > 0 else ~above
        members.append(member.nonzero()[0])
    at = np.concatenate(members) if len(members) > 1 else members[0]
    n = len(faces)
    up_sizes = np.bincount(face_of[above], minlength=n) + 2
    piece_sizes = [up_sizes, sizes + 4 - up_sizes][: len(sides)]  # each side's corners and both crossings
    offsets = np.zeros(n * len(sides) + 1, dtype=np.int64)
    np.concatenate(piece_sizes).cumsum(out=offsets[1:])
    return Pieces(
        corner.repeat(counts).take(at),
        ring_crossing.take(at),
        offsets,
        np.concatenate([faces] * len(sides)).astype(np.int64),
        np.repeat(np.array(sides, dtype=np.int8), n),
        n if sides[0] > 0 else None,
        off_plane=True,
    )


def _chords(p: np.ndarray, q: np.ndarray, winding: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chords along the line for the upper pieces, from the gaps between consecutive on-line points `p -> q`
    (left to right) and the face's winding number over each.

    A simple face winds once or not at all: a chord over each gap inside it. A face that crosses itself (the
    cap of a self-intersecting surface) can wind twice or backwards: a gap of winding w is then covered |w|
    times by nested chords, each from where the winding rose to where it falls again (right to left where it
    is negative), so every chord joins its own two points and each side of the face still closes.
    """
    if winding.min(initial=0) >= 0 and winding.max(initial=0) <= 1:
        inside = winding == 1
        return p[inside], q[inside]
    points = np.concatenate([p[:1], q])
    levels = np.concatenate([[0], winding, [0]])
    rising: list[int] = []
    falling: list[int] = []
    src: list[int] = []
    dst: list[int] = []
    for k, point in enumerate(points.tolist()):
        change = int(levels[k + 1] - levels[k])
        for _ in range(abs(change)):
            opened, closes = (rising, falling) if change > 0 else (falling, rising)
            if closes:
                start = closes.pop()
                src.append(start if change < 0 else point)
                dst.append(point if change < 0 else start)
            else:
                opened.append(point)
    return np.array(src, dtype=np.int64), np.array(dst, dtype=np.int64)


def _split_general(ctx: CutContext, corners: np.ndarray, face: int) -> Pieces:
    """Split one face that the plane crosses more than twice, or along its own edge."""
    crossed = ctx.cut_rank(ctx.corner_edges[corners]) >= 0
    counts = 1 + crossed
    ring_corner = np.repeat(corners, counts)
    ring_crossing = np.ones(len(ring_corner), dtype=bool)
    ring_crossing[offsets_from_sizes(counts)[:-1]] = False
    ring_side = np.where(ring_crossing, 0, ctx.side[ctx.corner_verts[ring_corner]])
    pts = ctx.element_positions(ring_corner, ring_crossing)

    face_normal = _newell_normal(pts)
    along = np.cross(ctx.normal, face_normal)
    if np.linalg.norm(along) < 1e-12:
        along = plane_basis(ctx.normal)[0]
    along /= np.linalg.norm(along)
    up = np.cross(face_normal, along)  # points to the upper side within the face
    xy = np.stack([pts @ along, pts @ up], axis=1)

    n = len(ring_corner)
    a = np.arange(n)
    b = (a + 1) % n
    sa, sb = ring_side[a], ring_side[b]
    on_line_edge = (sa == 0) & (sb == 0)
    upper = ((np.maximum(sa, sb) > 0) & (np.minimum(sa, sb) >= 0)) | (on_line_edge & (xy[b, 0] > xy[a, 0]))
    lower = ((np.minimum(sa, sb) < 0) & (np.maximum(sa, sb) <= 0)) | (on_line_edge & (xy[b, 0] < xy[a, 0]))

    # Chords: gaps between consecutive on-plane points along the line that lie inside the face.
    on_line = (ring_side == 0).nonzero()[0]
    on_line = on_line[np.argsort(xy[on_line, 0], kind="stable")]
    p, q = on_line[:-1], on_line[1:]
    adjacent = ((q - p) % n == 1) | ((p - q) % n == 1)
    long_enough = xy[q, 0] - xy[p, 0] > 1e-12 * (1.0 + np.abs(xy[:, 0]).max())
    candidates = ~adjacent & long_enough
    mids = 0.5 * (xy[p] + xy[q])
    winding = np.zeros(len(p), dtype=np.int64)
    if candidates.any():
        winding[candidates] = winding_numbers(mids[candidates], xy)
    chord_p, chord_q = _chords(p, q, winding)

    pieces = []
    for sign, ring_edges, chord_src, chord_dst in (
        (1, upper, chord_p, chord_q),
        (-1, lower, chord_q, chord_p),
    ):
        src = np.concatenate([a[ring_edges], chord_src])
        dst = np.concatenate([b[ring_edges], chord_dst])
        loops, _ = trace_loops(src, dst, xy[src], xy[dst])
        for loop in loops:
            nodes = src[loop].tolist()
            for simple_loop in split_at_repeats(nodes):
                elements = np.asarray([nodes[k] for k in simple_loop], dtype=np.int64)
                pieces.append((sign, elements))
    corner_list = [ring_corner[e] for _, e in pieces]
    crossing_list = [ring_crossing[e] for _, e in pieces]
    return Pieces(
        np.concatenate(corner_list) if pieces else np.zeros(0, np.int64),
        np.concatenate(crossing_list) if pieces else np.zeros(0, bool),
        offsets_from_sizes([len(e) for _, e in pieces]),
        np.full(len(pieces), face, dtype=np.int64),
        np.array([sign for sign, _ in pieces], dtype=np.int8),
    )


def _newell_normal(pts: np.ndarray) -> np.ndarray:
    nxt = np.roll(pts, -1, axis=0)
    normal = np.array(
        [
            np.sum((pts[:, 1] - nxt[:, 1]) * (pts[:, 2] + nxt[:, 2])),
            np.sum((pts[:, 2] - nxt[:, 2]) * (pts[:, 0] + nxt[:, 0])),
            np.sum((pts[:, 0] - nxt[:, 0]) * (pts[:, 1] + nxt[:, 1])),
        ]
    )
    length = np.linalg.norm(normal)
    return normal / length if length > 0 else np.array([0.0, 0.0, 1.0])


def _concatenate(parts: list[Pieces]) -> Pieces:
    parts = [p for p in parts if p.count]
    if len(parts) == 1 and parts[0].corner.dtype == np.int64 and parts[0].face.dtype == np.int64:
        return parts[0]
    if not parts:
        return Pieces(
            np.zeros(0, np.int64), np.zeros(0, bool), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int8)
        )
    offsets = [np.zeros(1, np.int64)]
    base = 0
    for p in parts:
        offsets.append(p.offsets[1:] + base)
        base += int(p.offsets[-1])
    return Pieces(
        np.concatenate([p.corner for p in parts]).astype(np.int64),
        np.concatenate([p.crossing for p in parts]),
        np.concatenate(offsets),
        np.concatenate([p.face for p in parts]).astype(np.int64),
        np.concatenate([p.side for p in parts]).astype(np.int8),
    )


def piece_edge_ids(
    ctx: CutContext,
    pieces: Pieces,
    edges: np.ndarray,
    ids: ExtendedEdges,
    vertices_on_plane: bool = True,
    nxt: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """The extended edge from each piece element to the next (`extended_ids`), the chords' pairs of extended
    vertices, each element's extended vertex, and where every piece has one chord, each chord in a piece of
    every half built (`_paired_chords`), those chords' elements (else None); without `vertices_on_plane`, no
    mesh vertex lies on the plane. `nxt`: each element's next in its piece, when known."""
    c = pieces.corner
    x = pieces.crossing
    if nxt is None:
        nxt = next_corners(pieces.offsets)
    xj = x[nxt]
    e = ctx.corner_edges[c].astype(np.int64)
    rank = ctx.cut_rank(e)
    orig = ctx.corner_verts[c].astype(np.int64)
    vert = np.where(x, ExtendedVertices(len(ctx.positions)).crossing(rank), orig)  # each element's vertex
    vi, vj = vert, vert[nxt]
    if pieces.off_plane:  # from a corner to the next, to its edge's crossing, or from a crossing to the corner after
        into_crossing, out_of_crossing, whole = ~x & xj, x & ~xj, ~x & ~xj
    else:
        cj = c[nxt]
        follows = cj == ctx.next_corner(c, pieces.face.repeat(pieces.sizes))
        into_crossing = ~x & xj & (cj == c)
        out_of_crossing = x & ~xj & follows
        whole = ~x & ~xj & follows & (rank < 0)
    edge_ids = np.full(len(c), -1, dtype=np.int64)
    first_end = edges[e, 0]
    edge_ids[into_crossing] = ids.half_at(rank, first_end == orig)[into_crossing]
    edge_ids[out_of_crossing] = ids.half_at(rank, first_end == orig[nxt])[out_of_crossing]
    edge_ids[whole] = e[whole]

    chord = edge_ids < 0
    span = len(ctx.positions) + ids.K + 1
    paired = None if vertices_on_plane else _paired_chords(pieces, chord.nonzero()[0], vi, vj, span)
    if paired is not None:
        at, chord_index, chord_verts = paired
        edge_ids[at] = ids.chord(chord_index)
    else:
        unique_keys, inverse = unique_inverse(pair_keys(vi[chord], vj[chord], span))
        chord_verts = pairs_of_keys(unique_keys, span)
        edge_ids[chord] = ids.chord(inverse)
    # A chord between two on-plane vertices may already exist as an edge of
    # another face; reuse it rather than make a duplicate edge.
    if vertices_on_plane:  # else every chord joins two crossings
        edge_ids, chord_verts = _reuse_existing(edge_ids, chord_verts, edges, ctx.side, ids, len(ctx.positions))
    return edge_ids, chord_verts, vert, None if paired is None else paired[0]


def _paired_chords(
    pieces: Pieces, at: np.ndarray, vi: np.ndarray, vj: np.ndarray, span: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Where each crossed face was split the simple way with no vertex on the plane, the chords' numbers as the
    general path's unique keys give them, found from the upper pieces alone: each upper piece has one chord
    element (`at`, the chord elements in order), and the lower piece of the same face, in the same place of
    the lower run, has it back the other way. The chord elements, their chord numbers and the chords' vertex
    pairs; None where the pieces are not so (then the general path)."""
    n = pieces.upper_count
    if n is None or not n or len(at) != pieces.count or pieces.count not in (n, 2 * n):
        return None
    up = at[:n]
    a, b = vi.take(up), vj.take(up)
    low, high = np.minimum(a, b), np.maximum(a, b)
    keys = low * span + high
    order = keys.argsort()
    ordered = keys.take(order)
    if not (ordered[1:] > ordered[:-1]).all():  # two pieces share a chord
        return None
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    if pieces.count == 2 * n:
        down = at[n:]
        if not (
            (pieces.face[:n] == pieces.face[n:]).all() and (vi.take(down) == b).all() and (vj.take(down) == a).all()
        ):
            return None
        rank = np.concatenate([rank, rank])
    return at, rank, columns(low.take(order), high.take(order))


def _reuse_existing(
    edge_ids: np.ndarray, chord_verts: np.ndarray, edges: np.ndarray, side: np.ndarray, ids: ExtendedEdges, V: int
) -> tuple[np.ndarray, np.ndarray]:
    if not len(chord_verts):
        return edge_ids, chord_verts.reshape(0, 2)
    both_orig = (chord_verts[:, 0] < V) & (chord_verts[:, 1] < V)  # neither a crossing
    if not both_orig.any():
        return edge_ids, chord_verts
    flat = (side[edges[:, 0]] == 0) & (side[edges[:, 1]] == 0)
    flat_ids = flat.nonzero()[0]
    if not len(flat_ids):
        return edge_ids, chord_verts
    span = V + ids.K + 1
    flat_keys = pair_keys(edges[flat_ids, 0], edges[flat_ids, 1], span)
    order = np.argsort(flat_keys)
    chord_keys = pair_keys(chord_verts[:, 0], chord_verts[:, 1], span)
    pos = np.minimum(flat_keys[order].searchsorted(chord_keys), len(order) - 1)
    existing = both_orig & (flat_keys[order][pos] == chord_keys)
    if not existing.any():
        return edge_ids, chord_verts
    # Renumber: existing chords point at the original edge, the rest close up.
    new_index = np.cumsum(~existing) - 1
    target = np.where(existing, flat_ids[order][pos], ids.chord(new_index))
    chord_mask = ids.is_chord(edge_ids)
    edge_ids = edge_ids.copy()
    edge_ids[chord_mask] = target[ids.chord_index(edge_ids[chord_mask])]
    return edge_ids, chord_verts[~existing]
