"""Chaining directed edges into closed loops.

Both the split of a concave face and the cap of a cut are the same problem:
a set of directed edges with their region on the left, to be followed into
closed loops. Where a node has one way out the loop just follows it; where it
has several (loops that touch at a vertex, the two sides of a bridge) the
loop takes the way out that is first clockwise from the way it came in, which
walks each region of a planar graph on its own.
"""

from __future__ import annotations

import math

import numpy as np

TAU = 2.0 * math.pi


def trace_loops(
    src: np.ndarray,
    dst: np.ndarray,
    src_xy: np.ndarray,
    dst_xy: np.ndarray,
    src_vertex: np.ndarray | None = None,
    dst_vertex: np.ndarray | None = None,
) -> tuple[list[list[int]], int]:
    """Follow the directed edges `src[i] -> dst[i]` into closed loops.

    `src_xy`/`dst_xy` are the 2D positions of each edge's ends in a frame whose
    normal faces the viewer of the regions (regions lie left of their edges).
    Where a node has several ways in and out, each way in takes a way out of its
    own, so coincident loops come out as separate loops; among ways out in the
    same direction it takes one starting at `dst_vertex` of the way in, when
    given (nodes being positions, that keeps a loop on one copy of a shell).
    Returns the loops as lists of edge indices in walking order, and the open
    chains left: maximal runs of edges that close into no loop.
    """
    if (src_vertex is None) != (dst_vertex is None):
        raise ValueError("trace_loops needs both src_vertex and dst_vertex, or neither")
    m = len(src)
    if m == 0:
        return [], 0
    src = np.asarray(src, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.int64)
    order = np.argsort(src, kind="stable")
    sorted_src = src[order]
    first = np.searchsorted(sorted_src, dst, "left")
    last = np.searchsorted(sorted_src, dst, "right")
    n_out = last - first
    nxt = np.full(m, -1, dtype=np.int64)
    single = n_out == 1
    nxt[single] = order[first[single]]
    multi = (n_out > 1).nonzero()[0]
    if len(multi):
        multi = multi[np.argsort(dst[multi], kind="stable")]
        starts = np.diff(dst[multi], prepend=-1).nonzero()[0]
        for group in np.split(multi, starts[1:]):
            ways_out = order[first[group[0]] : last[group[0]]]
            nxt[group] = _match_ways(group, ways_out, src_xy, dst_xy, src_vertex, dst_vertex)
    # Non-manifold input can send two edges into one: keep the first, the
    # other chain stays open.
    following = nxt[nxt >= 0]
    if len(following) and np.bincount(following).max() > 1:
        for i in (nxt >= 0).nonzero()[0][_duplicates(following)].tolist():
            nxt[i] = -1
    taken = np.zeros(m, dtype=bool)
    taken[nxt[nxt >= 0]] = True

    nxt_list = nxt.tolist()
    if taken.all():  # every edge has a way in and so a way out: the loops are the cycles of a permutation
        path = cycle_through_all(nxt_list)
        if path is not None:  # one loop of every edge (the usual outline)
            return [path], 0
    visited = [False] * m
    loops: list[list[int]] = []
    for start in range(m):
        if visited[start]:
            continue
        path = []
        i = start
        while i != -1 and not visited[i]:
            visited[i] = True
            path.append(i)
            i = nxt_list[i]
        if i == start:
            loops.append(path)
    # Each way out has at most one way in, so what is not a loop is a set of chains, each with one first edge.
    return loops, int(np.count_nonzero(~taken))


def cycle_through_all(nxt: list[int]) -> list[int] | None:
    """The walk from 0 along `nxt` (each index's successor) when it comes back to 0 through every index once,
    else None."""
    m = len(nxt)
    path = [0]
    i = nxt[0]
    while i and len(path) < m:
        path.append(i)
        i = nxt[i]
    # Back at 0 after m distinct steps (a step repeated before would cycle without it): every index once.
    return path if i == 0 and len(path) == m else None


def _match_ways(
    ways_in: np.ndarray,
    ways_out: np.ndarray,
    src_xy: np.ndarray,
    dst_xy: np.ndarray,
    src_vertex: np.ndarray | None,
    dst_vertex: np.ndarray | None,
) -> np.ndarray:
    """At one node, the way out each way in takes: the first clockwise from where it came from, each used once."""
    back = src_xy[ways_in] - dst_xy[ways_in]
    out = dst_xy[ways_out] - src_xy[ways_out]
    turn = (np.arctan2(back[:, 1], back[:, 0])[:, None] - np.arctan2(out[:, 1], out[:, 0])[None, :]) % TAU
    # Going straight back is the last resort (a spike), not the first choice.
    turn[turn < 1e-12] = TAU
    turn = np.round(turn, 9)  # ways out along one line (coincident edges) tie
    other_vertex = np.zeros(turn.shape, dtype=bool)
    if src_vertex is not None and dst_vertex is not None:
        other_vertex = src_vertex[ways_out][None, :] != dst_vertex[ways_in][:, None]
    chosen = np.full(len(ways_in), -1, dtype=np.int64)
    free = np.ones(len(ways_out), dtype=bool)
    for row in np.argsort(turn.min(axis=1), kind="stable").tolist():
        options = free.nonzero()[0]
        if not len(options):
            break
        best = options[np.lexsort((other_vertex[row, options], turn[row, options]))[0]]
        chosen[row] = ways_out[best]
        free[best] = False
    return chosen


def _duplicates(values: np.ndarray) -> np.ndarray:
    """Mask of entries whose value already appeared earlier in the array."""
    _, first_index = np.unique(values, return_index=True)
    mask = np.ones(len(values), dtype=bool)
    mask[first_index] = False
    return mask


def split_at_repeats(nodes: list[int]) -> list[list[int]]:
    """Split a closed walk that passes a node twice into simple loops (as index lists into `nodes`)."""
    if len(set(nodes)) == len(nodes):
        return [list(range(len(nodes)))]
    loops: list[list[int]] = []
    stack: list[int] = []
    where: dict[int, int] = {}
    for k, node in enumerate(nodes):
        if node in where:
            cut = where[node]
            loop = stack[cut:]
            for j in loop:
                where.pop(nodes[j], None)
            del stack[cut:]
            loops.append(loop)
        where[node] = len(stack)
        stack.append(k)
    loops.append(stack)
    return [loop for loop in loops if len(loop) >= 3]


def signed_area(xy: np.ndarray) -> float:
    """Shoelace area of a closed 2D polygon, positive when counter-clockwise."""
    x, y = xy[:, 0], xy[:, 1]
    if not len(x):
        return 0.0
    # x_i y_(i+1) - x_(i+1) y_i around the ring, without np.roll's copies
    return 0.5 * (float(x[:-1] @ y[1:] - x[1:] @ y[:-1]) + float(x[-1] * y[0] - x[0] * y[-1]))


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd test of many 2D points against one closed polygon."""
    up, down = _ray_crossings(points, polygon)
    return (up + down) % 2 == 1


def winding_numbers(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """How many times the closed polygon winds counter-clockwise around each 2D point (the nonzero rule)."""
    up, down = _ray_crossings(points, polygon)
    return up - down


def _ray_crossings(points: np.ndarray, polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each point, how many polygon edges running up and how many running down cross the ray to its right."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    px = points[:, 0:1]
    py = points[:, 1:2]
    above_a, above_b = a[:, 1] > py, b[:, 1] > py
    # Edges that do not straddle a point's line may divide by (near) zero; their x is never used.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x_cross = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    right = px < x_cross
    return np.count_nonzero(~above_a & above_b & right, axis=1), np.count_nonzero(above_a & ~above_b & right, axis=1)
