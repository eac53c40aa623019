"""Sealing a cut: chain the cut's edges into loops, sort loops into outlines and holes, fill each region.

The open boundary a cut leaves on one half is the set of that half's edges on
the plane that no other face of the half shares (edges used in both
directions cancel). Reversed, those edges run around the cap with the cap on
their left as seen from outside the half. Edges are chained by position, not
by vertex, so a mesh split at seams caps as its welded copy does.

Every loop adds one to the winding number of the section on its left, so the
cap that closes the half is the winding number's: a region is covered as many
times as loops wind around it, facing the way they run. Each loop is the outer
boundary of a level of winding or a hole in one, and a region with holes is
split into hole-free n-gons by two bridges per hole, one to the right and one
to the left, chosen as earcut chooses its bridge so that no bridge crosses an
edge. Overlapping, nested and coincident shells of one orientation then get
caps that close each half, and signed volumes add up.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..mesh.ragged import next_corners, offsets_from_sizes, pair_keys, pairs_of_keys
from .extended_ids import new_cap_edge
from .gather import sorted_unique
from .loops import cycle_through_all, points_in_polygon, signed_area, split_at_repeats, trace_loops

# How far right of its longest edge a loop's probe point lies, as a fraction of that edge.
_PROBE_OFFSET = 1e-7
# The frame's axes as a cap is seen from outside its half: seen from behind the plane, its first axis turns.
_FRONT, _BEHIND = np.ones(2), np.array([-1.0, 1.0])
_FRONT.flags.writeable = _BEHIND.flags.writeable = False


@dataclass
class OnPlaneEdges:
    """Directed edges of one half's faces that lie on the plane."""

    start: np.ndarray  # vertex (extended numbering: crossings follow the originals)
    end: np.ndarray
    edge: np.ndarray  # extended edge id
    end_corner: np.ndarray  # element at `end`, where the cap corner there takes its attributes
    end_crossing: np.ndarray
    start_node: np.ndarray  # the position `start` is at: vertices welded by position share one node
    end_node: np.ndarray
    rim: np.ndarray | None = None  # per edge: an open rim of the surface, not a section (see `mark_rims`)
    # Known distinct chords between distinct nodes (`layout`: paired chords, nothing welded): none cancels
    # another or joins a node to itself.
    plain: bool = False


def mark_rims(halves: list[OnPlaneEdges]) -> None:
    """Mark the edges on the plane that are a rim: used, by position, by one face of either half.

    Every edge of the section is shared by two faces, one on each side or both on one side, and every chord
    the plane draws through a face by its two pieces; an edge of the surface's own open border that lies in
    the plane has one face. A loop of rim edges only is a hole's border, not a section, and gets no cap.
    """
    starts = np.concatenate([h.start_node for h in halves])
    ends = np.concatenate([h.end_node for h in halves])
    if not len(starts):
        return
    keys = pair_keys(starts, ends, int(max(starts.max(), ends.max())) + 1)
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    rim = counts[inverse.reshape(-1)] == 1
    start = 0
    for h in halves:
        h.rim = rim[start : start + len(h.start)]
        start += len(h.start)


@dataclass
class CapFaces:
    """Cap faces as flat arrays; an edge is an extended edge or a new one, `extended_ids.new_cap_edge(k)`
    being `new_edges[k]`.

    New edges are the bridges into holes and, where the half is split at a seam
    along the cut, the cap's own edges beside the side faces' ones.
    """

    vertices: np.ndarray
    edges: np.ndarray
    offsets: np.ndarray
    source_corner: np.ndarray
    source_crossing: np.ndarray
    new_edges: np.ndarray  # (N, 2) vertex pairs
    loops: int = 0
    open_chains: int = 0  # chains of outline edges that close into no loop: outlines left uncapped
    boundary_edges: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # side edges on the outline
    boundary_new_edges: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # k of new outline edges
    # When the cap is one simple loop of every edge on the plane (the usual cut): its edges' start and end
    # vertices and their 2D coordinates, in walking order. The other half's cap is then that loop run backwards.
    walk: _Walk | None = None

    @property
    def count(self) -> int:
        return len(self.offsets) - 1


@dataclass
class _Walk:
    """A cap's one loop: its edges' start and end vertices and their 2D coordinates, in walking order."""

    src: np.ndarray
    dst: np.ndarray
    xy_src: np.ndarray
    xy_dst: np.ndarray
    order: np.ndarray  # the half's edge at each step
    plain: bool  # its half's edges on the plane were plain (`OnPlaneEdges.plain`)

    @functools.cached_property
    def span(self) -> int:
        """One more than its largest vertex."""
        return int(max(self.src.max(), self.dst.max())) + 1


@dataclass(frozen=True)
class _Boundary:
    """A half's edges on the plane reversed (so the cap lies on their left), one entry per edge: its start vertex,
    the start's welded node, the edge, the corner it came from, whether that is a crossing, the start's 2D point."""

    vertex: np.ndarray
    node: np.ndarray
    edge: np.ndarray
    corner: np.ndarray
    crossing: np.ndarray
    xy: np.ndarray


def build_caps(
    edges: OnPlaneEdges,
    vertex_xy: Callable[[np.ndarray], np.ndarray],
    seen_from_behind: bool = False,
    other: CapFaces | None = None,
) -> CapFaces:
    """Cap faces for one half; `vertex_xy(ids)` gives vertices' 2D coordinates in a frame of the plane.

    The frame sees the cap from outside the half, or with `seen_from_behind`
    from inside it: both halves of a cut can then fill their caps in one frame
    and get the same faces, turned opposite ways, so that their volumes add up
    exactly even where vertices snapped to the plane make the cap not quite flat.
    `other` is the other half's caps, when built: where its cap is one loop and this half's edges on the
    plane are its edges reversed, this half's loop is that one run backwards, and is not traced again.
    """
    if other is not None and other.walk is not None:
        reversed_walk = _reversed_walk(edges, other.walk)
        if reversed_walk is not None:  # a simple loop: no edge is shorter than the welding or cancels another
            order, xy_src = reversed_walk
            return _one_loop(
                _Boundary(edges.end, edges.end_node, edges.edge, edges.end_corner, edges.end_crossing, xy_src), order
            )
    kept = _kept_edges(edges)
    if kept is None:
        return _empty_caps()
    keep, existing = kept
    # Reversed, the boundary runs around the cap with the cap on its left.
    src, dst = edges.end[keep], edges.start[keep]
    src_node, dst_node = edges.end_node[keep], edges.start_node[keep]
    xy = vertex_xy(np.concatenate([src, dst]))
    xy_src, xy_dst = xy[: len(src)], xy[len(src) :]
    boundary = _Boundary(src, src_node, edges.edge[keep], edges.end_corner[keep], edges.end_crossing[keep], xy_src)
    if edges.plain and len(src) >= 3:
        plain_order = _plain_loop(src, dst)
        if plain_order is not None:
            return _one_walk(boundary, plain_order, src, dst, xy_src, xy_dst, True)
    # Tracing keeps the cap on the left of each edge, as seen from outside.
    outside = _BEHIND if seen_from_behind else _FRONT
    seen_src, seen_dst = (xy_src * outside, xy_dst * outside) if seen_from_behind else (xy_src, xy_dst)
    traced, open_chains = trace_loops(src_node, dst_node, seen_src, seen_dst, src, dst)
    if edges.rim is not None and edges.rim[keep].any():
        traced, open_chains = _without_rims(traced, edges.rim[keep], src_node, dst_node, seen_src, seen_dst)
    # One loop of every edge on the plane (none cancelled) through distinct nodes, each edge starting at the
    # vertex the one before ends at: the usual cut.
    if len(src) == len(edges.start) >= 3 and edges.rim is None and len(traced) == 1 and len(traced[0]) == len(src):
        order = np.asarray(traced[0])
        src_at, dst_at = src.take(order), dst.take(order)
        chained = (dst_at[:-1] == src_at[1:]).all() and dst_at[-1] == src_at[0]
        if chained and len(sorted_unique(src_node)) == len(src_node):
            return _one_walk(boundary, order, src, dst, xy_src, xy_dst, edges.plain)
    return _caps(traced, boundary, outside, edges, existing, open_chains)


def _one_walk(
    boundary: _Boundary,
    order: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    xy_src: np.ndarray,
    xy_dst: np.ndarray,
    plain: bool,
) -> CapFaces:
    """The cap of one simple loop, edges `order` in walking order, with its walk for the other half."""
    cap = _one_loop(boundary, order)
    cap.walk = _Walk(
        src.take(order), dst.take(order), xy_src.take(order, axis=0), xy_dst.take(order, axis=0), order, plain
    )
    return cap


def _plain_loop(src: np.ndarray, dst: np.ndarray) -> np.ndarray | None:
    """Plain edges' one loop through every edge from edge 0, each edge starting where the one before ends, as
    `trace_loops` walks it (their vertices are their nodes); None where they make no such loop."""
    m = len(src)
    low = int(src.min())
    if int(src.max()) - low + 1 != m:  # m distinct starts fill a range of m
        return None
    starting = np.full(m, -1, dtype=np.int64)
    starting[src - low] = np.arange(m)
    if not (starting >= 0).all():
        return None
    following = starting.take(dst - low, mode="clip")
    if not (src.take(following) == dst).all():  # an end where no edge starts
        return None
    path = cycle_through_all(following.tolist())
    return None if path is None else np.asarray(path, dtype=np.int64)


def _kept_edges(edges: OnPlaneEdges) -> tuple[np.ndarray | slice, set[tuple[int, int]]] | None:
    """Which of the half's edges on the plane bound its cap (a mask, or every one), and the node pairs of those
    that do not (its surface touches the plane inside the cap there); None when none bounds it."""
    if edges.plain:
        return (slice(None), set()) if len(edges.start) else None
    # An edge shorter than the welding tolerance joins a node to itself and bounds nothing.
    proper = edges.start_node != edges.end_node
    keep = np.zeros(len(proper), dtype=bool)
    keep[proper] = _uncancelled(edges.start_node[proper], edges.end_node[proper])
    inner = proper & ~keep
    # Edges the half already has on the plane (where its surface touches the
    # plane inside the cap): a bridge along one would make a second edge there.
    existing = {
        (min(a, b), max(a, b)) for a, b in zip(edges.start_node[inner].tolist(), edges.end_node[inner].tolist())
    }
    return (keep, existing) if keep.any() else None


def _reversed_walk(edges: OnPlaneEdges, walk: _Walk) -> tuple[np.ndarray, np.ndarray] | None:
    """Where `edges` reversed are the other half's loop `walk`, what tracing them would give: the one loop
    (edge indices in walking order), and the edges' starts' 2D coordinates.

    Edge j runs from `edges.end[j]` to `edges.start[j]`; if it is the other loop's edge r reversed, the edge
    after it is the other loop's edge r - 1 reversed, and tracing starts at edge 0.
    """
    m = len(walk.src)
    if len(edges.start) != m or edges.rim is not None:
        return None
    if edges.plain and walk.plain:
        # Both halves' edges are the chords of their pieces, the lower piece of a face in the place of the upper
        # one: edge j is the other loop's edge j reversed, at the step where the other walk has it.
        r = np.empty(m, dtype=np.int64)
        r[walk.order] = np.arange(m)
        return walk.order.take((int(r[0]) - np.arange(m)) % m), walk.xy_dst.take(r, axis=0)
    span = max(walk.span, int(edges.start.max()) + 1, int(edges.end.max()) + 1)
    other_keys = walk.src.astype(np.int64) * span + walk.dst
    order = other_keys.argsort()
    keys = edges.start.astype(np.int64) * span + edges.end  # this half's edge reversed, as the other loop has it
    at = np.minimum(other_keys.take(order).searchsorted(keys), m - 1)
    r = order.take(at)
    if not (other_keys.take(r) == keys).all():
        return None
    step = np.zeros(m, dtype=bool)
    step[r] = True
    if not step.all():
        return None
    edge_at = np.empty(m, dtype=np.int64)
    edge_at[r] = np.arange(m)
    # Edge j starts where the other loop's edge r[j] ends.
    return edge_at.take((int(r[0]) - np.arange(m)) % m), walk.xy_dst.take(r, axis=0)


def _one_loop(boundary: _Boundary, order: np.ndarray) -> CapFaces:
    """The cap of one simple loop of every outline edge, edges `order` in walking order, each starting at the
    vertex the one before ends at: what `_caps` makes of it (one face, every edge of it an outline edge), with
    each array gathered once."""
    n = len(order)
    src, src_node, eid, xy_src = boundary.vertex, boundary.node, boundary.edge, boundary.xy
    area = signed_area(xy_src.take(order, axis=0))
    if area:
        # `_Loop.oriented(positive=True)`, then `_Loop.reversed` for a loop that runs clockwise: either way the
        # walk's own order, started at its lowest node (the nodes are distinct).
        k = int(src_node.take(order).argmin())
        corner_at = edge_at = np.concatenate([order[k:], order[:k]]) if k else order
    else:  # no area: `oriented` turns it as it would a clockwise loop, and nothing turns it back
        steps = np.arange(n)
        corners, edges = -steps % n, n - 1 - steps
        shift = (steps + int(src_node.take(order.take(corners)).argmin())) % n
        corner_at, edge_at = order.take(corners.take(shift)), order.take(edges.take(shift))
    # Each take is a fresh array: those already of the type are not copied again.
    return CapFaces(
        vertices=np.asarray(src.take(corner_at), dtype=np.int64),
        edges=np.asarray(eid.take(edge_at), dtype=np.int64),
        offsets=np.array([0, n], dtype=np.int64),
        source_corner=np.asarray(boundary.corner.take(corner_at), dtype=np.int64),
        source_crossing=np.asarray(boundary.crossing.take(corner_at), dtype=bool),
        new_edges=np.zeros((0, 2), np.int64),
        loops=1,
        boundary_edges=np.sort(eid),  # distinct: each starts at its own node
    )


def _caps(
    traced: list[list[int]],
    boundary: _Boundary,
    outside: np.ndarray,
    edges: OnPlaneEdges,
    existing: set[tuple[int, int]],
    open_chains: int,
) -> CapFaces:
    """The cap faces of the traced loops of the half's outline edges (`boundary`)."""
    b = boundary
    loops: list[_Loop] = []
    for walk in traced:
        order = np.asarray(walk)
        for part in split_at_repeats(b.node[order].tolist()):
            sel = order[part]
            # After a split the edges of a part still chain: each part is a closed sub-walk.
            loops.append(_Loop(b.node[sel], b.vertex[sel], b.edge[sel], b.corner[sel], b.crossing[sel], b.xy[sel]))
    if not loops:
        return _empty_caps(open_chains)

    outer_of = _outer_of_holes([loop.xy * outside for loop in loops], [loop.nodes for loop in loops])
    faces: list[_Loop] = []
    for i, loop in enumerate(loops):
        if outer_of[i] >= 0:
            continue
        outer = loop.oriented(positive=True)
        holes = sorted(
            (loops[j].oriented(positive=False) for j in (outer_of == i).nonzero()[0].tolist()),
            key=lambda hole: int(hole.nodes[0]),
        )
        region = _fill_with_holes(outer, holes, existing) if holes else [outer]
        # Loops that run clockwise in the frame (seen from behind, an inward-facing
        # shell, a hole of its own): fill the region as if they did not, then turn the faces back.
        if loop.area < 0:
            region = [f.reversed() for f in region]
        faces.extend(region)
    return _cap_faces(faces, edges, np.concatenate([loop.edges for loop in loops]), len(loops), open_chains)


def _without_rims(
    traced: list[list[int]],
    rim: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    src_xy: np.ndarray,
    dst_xy: np.ndarray,
) -> tuple[list[list[int]], int]:
    """The loops that are not wholly rim, and the open chains of the section edges in no loop: a rim starts
    no cap and is no outline left open."""
    loops = [walk for walk in traced if not rim[walk].all()]
    rest = ~rim
    rest[np.concatenate(loops).astype(np.int64) if loops else []] = False
    _, open_chains = trace_loops(src[rest], dst[rest], src_xy[rest], dst_xy[rest])
    return loops, open_chains


@dataclass
class _Loop:
    nodes: np.ndarray  # positions, for chaining and nesting
    vertices: np.ndarray  # the vertex each cap corner uses
    edges: np.ndarray  # outline edge from corner k to corner k+1, or -1 for a bridge
    source_corner: np.ndarray
    source_crossing: np.ndarray
    xy: np.ndarray

    @functools.cached_property
    def area(self) -> float:
        return signed_area(self.xy)

    def _mapped(self, corner_order: np.ndarray, edge_order: np.ndarray) -> _Loop:
        return _Loop(
            self.nodes[corner_order],
            self.vertices[corner_order],
            self.edges[edge_order],
            self.source_corner[corner_order],
            self.source_crossing[corner_order],
            self.xy[corner_order],
        )

    def reversed(self) -> _Loop:
        """The loop the other way round, from the same first vertex (as Blender flips a face)."""
        n = len(self.nodes)
        edges = np.arange(n - 1, -1, -1)
        return self._mapped((edges + 1) % n, edges)  # corners 0, n - 1, ..., 1

    def oriented(self, positive: bool) -> _Loop:
        """Outer boundaries run counter-clockwise in the frame, holes clockwise, as the filling expects,
        starting at their lowest node so that the same loop is always filled the same way."""
        n = len(self.nodes)
        steps = np.arange(n)
        forward = (self.area > 0) == positive
        # Reversed, corner k is corner -k and edge k is edge n - 1 - k, as `reversed` gives them.
        corners, edges = (steps, steps) if forward else (-steps % n, n - 1 - steps)
        k = int(self.nodes[corners].argmin())
        if forward and k == 0:
            return self
        shift = (steps + k) % n
        return self._mapped(corners[shift], edges[shift])


def _concatenated(loops: list[_Loop]) -> _Loop:
    if len(loops) == 1:
        return loops[0]
    return _Loop(
        *(
            np.concatenate([getattr(loop, name) for loop in loops])
            for name in ("nodes", "vertices", "edges", "source_corner", "source_crossing", "xy")
        )
    )


def _empty_caps(open_chains: int = 0) -> CapFaces:
    z = np.zeros(0, np.int64)
    return CapFaces(z, z, np.zeros(1, np.int64), z, np.zeros(0, bool), np.zeros((0, 2), np.int64), 0, open_chains)


def _cap_faces(faces: list[_Loop], edges: OnPlaneEdges, outline: np.ndarray, loops: int, open_chains: int) -> CapFaces:
    """Flat arrays of the cap faces, with each face edge found among the half's edges on the plane or made new."""
    joined = _concatenated(faces)
    offsets = offsets_from_sizes([len(f.nodes) for f in faces])
    a, b = joined.vertices, joined.vertices[next_corners(offsets)]
    span = int(max(a.max(), edges.start.max(), edges.end.max())) + 1
    key = pair_keys(a, b, span)
    # Where a cap edge joins the same two vertices as an edge of the half, it is that edge.
    known_keys = pair_keys(edges.start, edges.end, span)
    order = known_keys.argsort(kind="stable")  # among equal keys, the first edge comes first
    known_keys = known_keys[order]
    at = np.minimum(known_keys.searchsorted(key), len(known_keys) - 1)
    known = known_keys[at] == key
    face_edges = np.empty(len(key), dtype=np.int64)
    face_edges[known] = edges.edge[order[at[known]]]
    if known.all():  # the usual cap: every edge of it is an edge of the half already
        new_keys, new_index = np.zeros(0, np.int64), np.zeros(0, np.int64)
        boundary_new_edges = new_index
    else:
        new_keys, new_index = np.unique(key[~known], return_inverse=True)
        new_index = new_index.reshape(-1)
        boundary_new_edges = np.unique(new_index[joined.edges[~known] >= 0])
    face_edges[~known] = new_cap_edge(new_index)
    return CapFaces(
        vertices=joined.vertices.astype(np.int64),
        edges=face_edges,
        offsets=offsets,
        source_corner=joined.source_corner.astype(np.int64),
        source_crossing=joined.source_crossing.astype(bool),
        new_edges=pairs_of_keys(new_keys, span),
        loops=loops,
        open_chains=open_chains,
        boundary_edges=sorted_unique(outline),
        boundary_new_edges=boundary_new_edges,
    )


def _uncancelled(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Mask of directed edges not matched by an edge the other way (interior edges cancel)."""
    if not len(start):
        return np.zeros(0, dtype=bool)
    span = int(max(start.max(), end.max())) + 1
    key = start.astype(np.int64) * span + end
    opposite = end.astype(np.int64) * span + start
    ordered = np.sort(key)
    if (ordered[1:] != ordered[:-1]).all():  # no edge twice (the usual cut): only edges both ways cancel
        at = np.minimum(np.searchsorted(ordered, opposite), len(ordered) - 1)
        return ordered[at] != opposite
    uniq, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    pos = np.minimum(uniq.searchsorted(opposite), len(uniq) - 1)
    opposite_count = np.where(uniq[pos] == opposite, counts[pos], 0)
    # The rank of each edge among the edges with its key, in input order.
    order = np.argsort(inverse, kind="stable")
    group_start = offsets_from_sizes(counts)[:-1]
    rank = np.empty(len(key), dtype=np.int64)
    rank[order] = np.arange(len(key)) - group_start[inverse[order]]
    return rank < counts[inverse] - opposite_count


def _outer_of_holes(loop_xy: list[np.ndarray], loop_nodes: list[np.ndarray]) -> np.ndarray:
    """For each loop (in the frame where its region is on its left), the loop it is a hole in, or -1.

    Just right of a loop the winding number is w, just left of it w + 1. Where
    w + 1 >= 1 the loop bounds the region of winding >= w + 1: it is that
    region's outline if it runs counter-clockwise, else a hole in it. Where
    w + 1 <= 0 it bounds the region of winding <= w, which clockwise loops
    outline. A hole belongs to the smallest outline of its level around it; one
    with none around it (loops that cross) is filled on its own, which keeps the
    winding number, and so the volume, right.
    """
    m = len(loop_xy)
    if m == 1:
        return np.full(1, -1, dtype=np.int64)
    area = np.array([signed_area(xy) for xy in loop_xy])
    sign = np.where(area >= 0, 1, -1)
    twins, twin_winding = _twins(loop_nodes, sign)
    right, left = _probes(loop_xy)
    lo = np.array([xy.min(axis=0) for xy in loop_xy])
    hi = np.array([xy.max(axis=0) for xy in loop_xy])
    inside_right = _probes_inside(right, loop_xy, lo, hi) & (twins[:, None] != twins[None, :])
    winding = inside_right.astype(np.int64) @ sign + twin_winding
    positive = winding + 1 >= 1
    level = np.where(positive, winding + 1, winding)
    outline = (sign > 0) == positive
    outer_of = np.full(m, -1, dtype=np.int64)
    holes = (~outline).nonzero()[0]
    if not len(holes):
        return outer_of
    inside_left = _probes_inside(left[holes], loop_xy, lo, hi)
    for row, i in enumerate(holes.tolist()):
        candidates = (inside_left[row] & outline & (level == level[i])).nonzero()[0]
        if len(candidates):
            outer_of[i] = candidates[np.argmin(np.abs(area[candidates]))]
    return outer_of


def _probes(loop_xy: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Points just right and just left of the middle of each loop's longest edge."""
    right, left = [], []
    for xy in loop_xy:
        d = np.roll(xy, -1, axis=0) - xy
        k = int(np.argmax(np.einsum("ij,ij->i", d, d)))
        middle = xy[k] + 0.5 * d[k]
        offset = _PROBE_OFFSET * np.array([d[k, 1], -d[k, 0]])
        right.append(middle + offset)
        left.append(middle - offset)
    return np.array(right), np.array(left)


def _probes_inside(probes: np.ndarray, loop_xy: list[np.ndarray], lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """inside[i, j]: probe i lies inside loop j (even-odd)."""
    in_box = np.asarray((probes[:, None, :] >= lo[None]).all(-1) & (probes[:, None, :] <= hi[None]).all(-1))
    inside = np.zeros(in_box.shape, dtype=bool)
    for j in np.flatnonzero(in_box.any(axis=0)).tolist():
        rows = in_box[:, j].nonzero()[0]
        inside[rows, j] = np.asarray(points_in_polygon(probes[rows], loop_xy[j]))
    return inside


def _twins(loop_nodes: list[np.ndarray], sign: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Groups of loops through the same nodes the same way (coincident shells), and the winding the
    loops of its group give just right of each loop, as if each lay just inside the one before.

    Right of a counter-clockwise loop, the twins before it wind around it; right
    of a clockwise one (inside it), it and the twins before it do, the other way.
    """
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, nodes in enumerate(loop_nodes):
        k = int(np.argmin(nodes))
        groups.setdefault((int(sign[i]),) + tuple(np.roll(nodes, -k).tolist()), []).append(i)
    group = np.zeros(len(loop_nodes), dtype=np.int64)
    winding = np.zeros(len(loop_nodes), dtype=np.int64)
    for g, ((s, *_), members) in enumerate(groups.items()):
        for rank, i in enumerate(members):
            group[i] = g
            winding[i] = rank if s > 0 else -(rank + 1)
    return group, winding


def _fill_with_holes(outer: _Loop, holes: list[_Loop], existing: set[tuple[int, int]]) -> list[_Loop]:
    """Split a region with holes into hole-free faces joined by bridge edges."""
    loops = [outer] + holes
    joined = _concatenated(loops)
    following = next_corners(offsets_from_sizes([len(loop.nodes) for loop in loops]))
    bridges = np.asarray(_find_bridges(loops, joined, existing), dtype=np.int64).reshape(-1, 2)
    src = np.concatenate([np.arange(len(following)), bridges[:, 0], bridges[:, 1]])
    dst = np.concatenate([following, bridges[:, 1], bridges[:, 0]])
    outline = np.concatenate([joined.edges, np.full(2 * len(bridges), -1, dtype=np.int64)])
    traced, _ = trace_loops(
        joined.nodes[src], joined.nodes[dst], joined.xy[src], joined.xy[dst], joined.vertices[src], joined.vertices[dst]
    )
    faces = []
    for walk in traced:
        order = np.asarray(walk)
        for part in split_at_repeats(joined.nodes[src[order]].tolist()):
            sel = order[part]
            idx = src[sel]
            faces.append(
                _Loop(
                    joined.nodes[idx],
                    joined.vertices[idx],
                    outline[sel],
                    joined.source_corner[idx],
                    joined.source_crossing[idx],
                    joined.xy[idx],
                )
            )
    return faces


def _find_bridges(loops: list[_Loop], joined: _Loop, existing: set[tuple[int, int]]) -> list[tuple[int, int]]:
    """Corner pairs (indices into `joined`) of the bridges for `loops` (the outer one first): for each hole
    one from its rightmost corner to the right and one from its leftmost to the left, found as earcut finds
    them. No bridge runs along an edge the half already has on the plane (`existing`).
    """
    nodes, xy = joined.nodes, joined.xy
    offsets = offsets_from_sizes([len(loop.nodes) for loop in loops])
    following = next_corners(offsets)
    preceding = np.empty_like(following)
    preceding[following] = np.arange(len(following))
    partners: dict[int, list[int]] = {}
    for a, b in existing:
        partners.setdefault(a, []).append(b)
        partners.setdefault(b, []).append(a)
    segments = _Segments(xy, xy[following], nodes, nodes[following])
    bridges: list[tuple[int, int]] = []
    joined_pairs = {(min(a, b), max(a, b)) for a, b in zip(segments.node_a.tolist(), segments.node_b.tolist())}
    holes = [(start, end, xy[start:end]) for start, end in zip(offsets[1:-1].tolist(), offsets[2:].tolist())]
    for mirror in (1.0, -1.0):
        # Right bridges from the hole reaching furthest right first, then the mirror image.
        for start, end, hole_xy in sorted(holes, key=lambda h: -(mirror * h[2][:, 0]).max()):
            # From the hole's corner furthest that way; where an edge the half has on the plane blocks its
            # bridge, from the next one: a hole left with one bridge would be filled as a face of its own.
            for corner in (start + np.argsort(-mirror * hole_xy[:, 0], kind="stable")).tolist():
                # Where another loop touches the hole at this corner, the ray may run into that loop; the
                # loops are joined there already, and that loop's own bridges serve both.
                touching = (nodes == nodes[corner]).nonzero()[0]
                touching = touching[touching != corner]
                ray_end = xy[corner] + np.array([mirror, 0.0])
                if len(touching) and not _locally_inside(xy, preceding, following, ray_end, touching).all():
                    break
                blocked = partners.get(int(nodes[corner]), [])

                def allowed(
                    ids: np.ndarray,
                    corner: int = corner,
                    blocked: list[int] = blocked,
                    start: int = start,
                    end: int = end,
                ) -> np.ndarray:
                    """Corners that may be the other end: not on the hole itself, not joined to it on the plane
                    already, and with the bridge leaving them into the region (earcut's sector test)."""
                    ok = (nodes[ids] != nodes[corner]) & ((ids < start) | (ids >= end))
                    if blocked:
                        ok &= ~np.isin(nodes[ids], blocked)
                    return ok & _locally_inside(xy, preceding, following, xy[corner], ids)

                target = _visible_vertex(corner, np.array([mirror, 1.0]), xy, segments, allowed)
                if target is None:
                    continue
                # Two holes side by side can pick the same bridge from both ends, and a hole
                # touching another loop at a vertex can pick that loop's edge there; these
                # vertices are joined already.
                key = (min(int(nodes[corner]), int(nodes[target])), max(int(nodes[corner]), int(nodes[target])))
                if key not in joined_pairs:
                    joined_pairs.add(key)
                    bridges.append((corner, target))
                    segments = segments.plus(xy[corner], xy[target], nodes[corner], nodes[target])
                break
    return bridges


@dataclass(frozen=True)
class _Segments:
    """The edges a bridge must not cross: the loops' and the bridges made so far."""

    a: np.ndarray
    b: np.ndarray
    node_a: np.ndarray
    node_b: np.ndarray

    def plus(self, a: np.ndarray, b: np.ndarray, node_a: np.ndarray, node_b: np.ndarray) -> _Segments:
        return _Segments(
            np.vstack([self.a, a]),
            np.vstack([self.b, b]),
            np.append(self.node_a, node_a),
            np.append(self.node_b, node_b),
        )


def _locally_inside(
    xy: np.ndarray, preceding: np.ndarray, following: np.ndarray, point: np.ndarray, corners: np.ndarray
) -> np.ndarray:
    """For each of `corners`, whether the way from it to `point` leaves it into the region (left of its loop)."""

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    at = xy[corners]
    way = point - at
    out, back = xy[following[corners]] - at, xy[preceding[corners]] - at
    after_out = cross(out, way) > 0
    before_back = cross(way, back) > 0
    convex = cross(-back, out) >= 0
    return np.where(convex, after_out & before_back, after_out | before_back)


def _visible_vertex(
    corner: int, flip: np.ndarray, xy: np.ndarray, segments: _Segments, allowed: Callable[[np.ndarray], np.ndarray]
) -> int | None:
    """Index (into `xy`) of an `allowed` corner right of `corner` (in the frame mirrored by `flip`) that a
    straight bridge from it reaches.

    As in earcut: cast a ray to the right, take the nearer end of the first
    edge it hits, then prefer any corner inside the triangle between the start,
    the hit and that end that makes the smallest angle with the ray; such a
    corner is always in sight.
    """
    xy = xy * flip
    seg_a, seg_b = segments.a * flip, segments.b * flip
    mx, my = xy[corner]
    m_node = segments.node_a[corner]
    touches_m = (segments.node_a == m_node) | (segments.node_b == m_node)
    straddle = ((seg_a[:, 1] > my) != (seg_b[:, 1] > my)) & ~touches_m
    if not straddle.any():
        return None
    a, b = seg_a[straddle], seg_b[straddle]
    x_hit = a[:, 0] + (my - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    ahead = x_hit > mx
    if not ahead.any():
        return None
    k = ahead.nonzero()[0][np.argmin(x_hit[ahead])]
    hit = np.array([x_hit[k], my])
    end = a[k] if a[k, 0] >= b[k, 0] else b[k]
    candidates = (xy[:, 0] >= mx).nonzero()[0]
    candidates = candidates[_in_triangle(xy[candidates], xy[corner], hit, end)]
    candidates = candidates[allowed(candidates)]
    if len(candidates):
        pts = xy[candidates]
        angle = np.abs(np.arctan2(pts[:, 1] - my, pts[:, 0] - mx))
        dist = np.hypot(pts[:, 0] - mx, pts[:, 1] - my)
        best = np.lexsort((dist, np.round(angle, 12)))[0]
        return int(candidates[best])
    at_end = (xy == end).all(axis=1).nonzero()[0]
    at_end = at_end[allowed(at_end)]
    return int(at_end[0]) if len(at_end) else None


def _in_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Points inside or on a triangle of either winding."""

    def cross(u: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        return (v[0] - u[0]) * (w[:, 1] - u[1]) - (v[1] - u[1]) * (w[:, 0] - u[0])

    d1, d2, d3 = cross(a, b, p), cross(b, c, p), cross(c, a, p)
    eps = 1e-12 * (1.0 + np.abs(p).max(initial=0.0))
    neg = (d1 < -eps) | (d2 < -eps) | (d3 < -eps)
    pos = (d1 > eps) | (d2 > eps) | (d3 > eps)
    return ~(neg & pos)
