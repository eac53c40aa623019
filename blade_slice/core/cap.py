"""Sealing a cut: chain the cut's edges into loops, nest them, fill each region.

The open boundary a cut leaves on one half is the set of that half's edges on
the plane that no other face of the half shares (edges used in both
directions cancel). Reversed, those edges run around the cap with the cap on
their left as seen from outside the half. Loops are nested by containment
(even depth: an outer boundary or an island, odd depth: a hole), and a region
with holes is split into hole-free n-gons by two bridges per hole, one to the
right and one to the left, chosen as earcut chooses its bridge so that no
bridge crosses an edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .loops import points_in_polygon, signed_area, split_at_repeats, trace_loops


@dataclass
class OnPlaneEdges:
    """Directed edges of one half's faces that lie on the plane."""

    start: np.ndarray  # vertex (extended numbering: crossings follow the originals)
    end: np.ndarray
    edge: np.ndarray  # extended edge id
    end_corner: np.ndarray  # element at `end`, where the cap corner there takes its attributes
    end_crossing: np.ndarray


@dataclass
class CapFaces:
    """Cap faces as flat arrays; edge ids < 0 are bridges, `-1 - k` being `bridges[k]`."""

    vertices: np.ndarray
    edges: np.ndarray
    offsets: np.ndarray
    source_corner: np.ndarray
    source_crossing: np.ndarray
    bridges: np.ndarray  # (B,2) vertex pairs
    loops: int = 0
    open_chains: int = 0
    boundary_edges: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def count(self) -> int:
        return len(self.offsets) - 1


def cap_frame(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit axes spanning the plane, with `e1 x e2 = normal`.

    They depend on the normal alone, so every cut by the same plane, and every
    later cut of a fragment, projects its cap the same way.
    """
    reference = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = np.cross(reference, normal)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    return e1, e2


def build_caps(edges: OnPlaneEdges, vertex_xy: "callable", seen_from_behind: bool = False) -> CapFaces:
    """Cap faces for one half; `vertex_xy(ids)` gives vertices' 2D coordinates in a frame of the plane.

    The frame sees the cap from outside the half, or with `seen_from_behind`
    from inside it: both halves of a cut can then fill their caps in one frame
    and get the same faces, turned opposite ways, so that their volumes add up
    exactly even where vertices snapped to the plane make the cap not quite flat.
    """
    keep = _uncancelled(edges.start, edges.end)
    # Edges the half already has on the plane (where its surface touches the
    # plane inside the cap): a bridge along one would make a second edge there.
    existing = {(min(a, b), max(a, b)) for a, b in zip(edges.start[~keep].tolist(), edges.end[~keep].tolist())}
    # Reversed, the boundary runs around the cap with the cap on its left.
    src, dst = edges.end[keep], edges.start[keep]
    eid = edges.edge[keep]
    src_corner, src_crossing = edges.end_corner[keep], edges.end_crossing[keep]
    if not len(src):
        return _empty_caps()
    xy_src, xy_dst = vertex_xy(src), vertex_xy(dst)
    # Tracing keeps the cap on the left of each edge, as seen from outside.
    outside = np.array([-1.0, 1.0]) if seen_from_behind else np.ones(2)
    traced, open_chains = trace_loops(src, dst, xy_src * outside, xy_dst * outside)

    loops: list[_Loop] = []
    for order in traced:
        order = np.asarray(order)
        nodes = src[order].tolist()
        for part in split_at_repeats(nodes):
            sel = order[part]
            # After a split the edges of a part still chain: each part is a closed sub-walk.
            loops.append(_Loop(src[sel], eid[sel], src_corner[sel], src_crossing[sel], xy_src[sel]))
    if not loops:
        return _empty_caps(open_chains)

    depth, parent = _nest(loops)
    faces: list[_Loop] = []
    bridges: list[tuple[int, int]] = []
    for i, loop in enumerate(loops):
        if depth[i] % 2:
            continue
        outer = loop.oriented(positive=True)
        holes = sorted((loops[j].oriented(positive=False) for j in range(len(loops)) if parent[j] == i),
                       key=lambda hole: int(hole.vertices[0]))
        region = _fill_with_holes(outer, holes, bridges, existing) if holes else [outer]
        # Loops that run clockwise in the frame (seen from behind, or a mesh whose faces
        # point inward): fill the region as if they did not, then turn the faces back.
        if loop.area < 0:
            region = [f.reversed() for f in region]
        faces.extend(region)

    sizes = np.array([len(f.vertices) for f in faces], dtype=np.int64)
    offsets = np.zeros(len(faces) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    boundary = np.unique(np.concatenate([l.edges for l in loops]))
    return CapFaces(
        vertices=np.concatenate([f.vertices for f in faces]).astype(np.int64),
        edges=np.concatenate([f.edges for f in faces]).astype(np.int64),
        offsets=offsets,
        source_corner=np.concatenate([f.source_corner for f in faces]).astype(np.int64),
        source_crossing=np.concatenate([f.source_crossing for f in faces]).astype(bool),
        bridges=np.asarray(bridges, dtype=np.int64).reshape(-1, 2),
        loops=len(loops),
        open_chains=open_chains,
        boundary_edges=boundary[boundary >= 0],
    )


@dataclass
class _Loop:
    vertices: np.ndarray
    edges: np.ndarray  # edge from vertices[k] to vertices[k+1]
    source_corner: np.ndarray
    source_crossing: np.ndarray
    xy: np.ndarray

    @property
    def area(self) -> float:
        return signed_area(self.xy)

    def reversed(self) -> "_Loop":
        """The loop the other way round, from the same first vertex (as Blender flips a face)."""
        def back(a):
            return np.roll(a[::-1], 1, axis=0)
        return _Loop(back(self.vertices), self.edges[::-1], back(self.source_corner), back(self.source_crossing),
                     back(self.xy))

    def oriented(self, positive: bool) -> "_Loop":
        """Outer boundaries run counter-clockwise in the frame, holes clockwise, as the filling expects,
        starting at their lowest vertex so that the same loop is always filled the same way.

        The loops of an outward-facing mesh seen from outside already run so;
        seen from behind, or those of a mesh whose faces point inward, run the other way.
        """
        loop = self if (self.area > 0) == positive else self.reversed()
        k = int(np.argmin(loop.vertices))
        return _Loop(np.roll(loop.vertices, -k), np.roll(loop.edges, -k), np.roll(loop.source_corner, -k),
                     np.roll(loop.source_crossing, -k), np.roll(loop.xy, -k, axis=0))


def _empty_caps(open_chains: int = 0) -> CapFaces:
    z = np.zeros(0, np.int64)
    return CapFaces(z, z, np.zeros(1, np.int64), z, np.zeros(0, bool), np.zeros((0, 2), np.int64), 0, open_chains)


def _uncancelled(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Mask of directed edges not matched by an edge the other way (interior edges cancel)."""
    if not len(start):
        return np.zeros(0, dtype=bool)
    span = int(max(start.max(), end.max())) + 1
    key = start.astype(np.int64) * span + end
    opposite = end.astype(np.int64) * span + start
    uniq, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    pos = np.clip(np.searchsorted(uniq, opposite), 0, len(uniq) - 1)
    opposite_count = np.where(uniq[pos] == opposite, counts[pos], 0)
    # The rank of each edge among the edges with its key, in input order.
    order = np.argsort(inverse, kind="stable")
    group_start = np.zeros(len(uniq), dtype=np.int64)
    np.cumsum(counts[:-1], out=group_start[1:])
    rank = np.empty(len(key), dtype=np.int64)
    rank[order] = np.arange(len(key)) - group_start[inverse[order]]
    return rank < counts[inverse] - opposite_count


def _nest(loops: list[_Loop]) -> tuple[np.ndarray, np.ndarray]:
    """Containment depth of every loop and, for holes, the outer loop they belong to."""
    m = len(loops)
    depth = np.zeros(m, dtype=np.int64)
    parent = np.full(m, -1, dtype=np.int64)
    if m == 1:
        return depth, parent
    lo = np.array([l.xy.min(axis=0) for l in loops])
    hi = np.array([l.xy.max(axis=0) for l in loops])
    # A point on the first edge, not a vertex, is less likely to touch another loop.
    probe = np.array([0.5 * (l.xy[0] + l.xy[1 % len(l.xy)]) for l in loops])
    in_box = (probe[:, None, :] >= lo[None]).all(-1) & (probe[:, None, :] <= hi[None]).all(-1)
    np.fill_diagonal(in_box, False)
    contains = np.zeros((m, m), dtype=bool)  # contains[i, j]: loop j contains loop i
    for j in np.flatnonzero(in_box.any(axis=0)).tolist():
        rows = np.flatnonzero(in_box[:, j])
        contains[rows, j] = points_in_polygon(probe[rows], loops[j].xy)
    depth = contains.sum(axis=1)
    area = np.abs([l.area for l in loops])
    for i in np.flatnonzero(depth % 2 == 1).tolist():
        outers = np.flatnonzero(contains[i] & (depth == depth[i] - 1))
        if len(outers):
            parent[i] = outers[np.argmin(area[outers])]
    return depth, parent


def _fill_with_holes(outer: _Loop, holes: list[_Loop], bridges: list[tuple[int, int]],
                     existing: set[tuple[int, int]]) -> list[_Loop]:
    """Split a region with holes into hole-free faces joined by bridge edges."""
    loops = [outer] + holes
    vertices = np.concatenate([l.vertices for l in loops])
    xy = np.concatenate([l.xy for l in loops])
    new_bridges = _find_bridges(loops, existing)
    first_bridge = len(bridges)
    bridges.extend(new_bridges)
    src = np.concatenate([l.vertices for l in loops] + [np.array([b[0] for b in new_bridges] + [b[1] for b in new_bridges], dtype=np.int64)])
    dst = np.concatenate([np.roll(l.vertices, -1) for l in loops] + [np.array([b[1] for b in new_bridges] + [b[0] for b in new_bridges], dtype=np.int64)])
    bridge_ids = -1 - (first_bridge + np.arange(len(new_bridges)))
    eid = np.concatenate([l.edges for l in loops] + [bridge_ids, bridge_ids])
    lookup = {int(v): i for i, v in enumerate(vertices.tolist())}
    src_index = np.array([lookup[int(v)] for v in src.tolist()])
    dst_index = np.array([lookup[int(v)] for v in dst.tolist()])
    corner = np.concatenate([l.source_corner for l in loops])
    crossing = np.concatenate([l.source_crossing for l in loops])
    traced, _ = trace_loops(src, dst, xy[src_index], xy[dst_index])
    faces = []
    for order in traced:
        order = np.asarray(order)
        nodes = src[order].tolist()
        for part in split_at_repeats(nodes):
            sel = order[part]
            idx = src_index[sel]
            faces.append(_Loop(src[sel], eid[sel], corner[idx], crossing[idx], xy[idx]))
    return faces


def _find_bridges(loops: list[_Loop], existing: set[tuple[int, int]]) -> list[tuple[int, int]]:
    """Vertex pairs of the bridges for `loops` (the outer one first), none along an `existing` edge.

    The bridges depend on the direction of the rays; when one would run along
    an existing edge, a turned frame gives other bridges.
    """
    for turn in range(4):
        c, s = np.cos(turn), np.sin(turn)
        rotation = np.array([[c, s], [-s, c]])
        found = _bridges_in_frame(loops, [l.xy @ rotation for l in loops])
        if not any((min(a, b), max(a, b)) in existing for a, b in found):
            break
    return found


def _bridges_in_frame(loops: list[_Loop], loop_xy: list[np.ndarray]) -> list[tuple[int, int]]:
    vertices = np.concatenate([l.vertices for l in loops])
    xy = np.concatenate(loop_xy)
    seg_a = xy
    seg_b = np.concatenate([np.roll(p, -1, axis=0) for p in loop_xy])
    seg_na = vertices
    seg_nb = np.concatenate([np.roll(l.vertices, -1) for l in loops])
    bridges: list[tuple[int, int]] = []
    joined = {(min(a, b), max(a, b)) for a, b in zip(seg_na.tolist(), seg_nb.tolist())}
    holes = list(zip(loops[1:], loop_xy[1:]))
    for mirror in (1.0, -1.0):
        # Right bridges from the hole reaching furthest right first, then the mirror image.
        for hole, hole_xy in sorted(holes, key=lambda h: -(mirror * h[1][:, 0]).max()):
            k = int(np.argmax(mirror * hole_xy[:, 0]))
            flip = np.array([mirror, 1.0])
            target = _visible_vertex(hole_xy[k] * flip, int(hole.vertices[k]), seg_a * flip, seg_b * flip,
                                     seg_na, seg_nb, xy * flip, vertices)
            if target is None:
                continue
            pair = (int(hole.vertices[k]), int(vertices[target]))
            # Two holes side by side can pick the same bridge from both ends, and a hole
            # touching another loop at a vertex can pick that loop's edge there; these
            # vertices are joined already.
            key = (min(pair), max(pair))
            if key in joined:
                continue
            joined.add(key)
            bridges.append(pair)
            seg_a = np.vstack([seg_a, hole_xy[k]])
            seg_b = np.vstack([seg_b, xy[target]])
            seg_na = np.append(seg_na, hole.vertices[k])
            seg_nb = np.append(seg_nb, vertices[target])
    return bridges


def _visible_vertex(m, m_vertex, seg_a, seg_b, seg_na, seg_nb, xy, vertices):
    """Index (into `xy`) of a vertex right of `m` that a straight bridge from `m` reaches.

    As in earcut: cast a ray to the right, take the nearer end of the first
    edge it hits, then prefer any vertex inside the triangle between `m`, the
    hit and that end that makes the smallest angle with the ray; such a
    vertex is always in sight.
    """
    mx, my = m
    touches_m = (seg_na == m_vertex) | (seg_nb == m_vertex)
    straddle = ((seg_a[:, 1] > my) != (seg_b[:, 1] > my)) & ~touches_m
    if not straddle.any():
        return None
    a, b = seg_a[straddle], seg_b[straddle]
    x_hit = a[:, 0] + (my - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    ahead = x_hit > mx
    if not ahead.any():
        return None
    k = np.flatnonzero(ahead)[np.argmin(x_hit[ahead])]
    hit = np.array([x_hit[k], my])
    end = a[k] if a[k, 0] >= b[k, 0] else b[k]
    candidates = np.flatnonzero((vertices != m_vertex) & (xy[:, 0] >= mx))
    pts = xy[candidates]
    inside = _in_triangle(pts, np.asarray(m), hit, end)
    if inside.any():
        pts, candidates = pts[inside], candidates[inside]
        angle = np.abs(np.arctan2(pts[:, 1] - my, pts[:, 0] - mx))
        dist = np.hypot(pts[:, 0] - mx, pts[:, 1] - my)
        best = np.lexsort((dist, np.round(angle, 12)))[0]
        return int(candidates[best])
    at_end = np.flatnonzero((xy == end).all(axis=1) & (vertices != m_vertex))
    return int(at_end[0]) if len(at_end) else None


def _in_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Points inside or on a triangle of either winding."""
    def cross(u, v, w):
        return (v[0] - u[0]) * (w[:, 1] - u[1]) - (v[1] - u[1]) * (w[:, 0] - u[0])
    d1, d2, d3 = cross(a, b, p), cross(b, c, p), cross(c, a, p)
    eps = 1e-12 * (1.0 + np.abs(p).max(initial=0.0))
    neg = (d1 < -eps) | (d2 < -eps) | (d3 < -eps)
    pos = (d1 > eps) | (d2 > eps) | (d3 > eps)
    return ~(neg & pos)
