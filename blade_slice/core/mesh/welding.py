"""Which points are one point, and which elements are connected: welding by position.

Meshes from glTF, FBX and OBJ, and Blender's text objects, are split at UV seams,
hard edges and flat shading: one position holds several vertices. Caps and parts
are found by position, so such a mesh cuts like its welded copy; the mesh itself
keeps its split vertices.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .ragged import pair_keys

# An oblique direction: points that are close are close along it, and distinct points rarely tie on it.
SWEEP = np.array([1.0, 0.61803398875, 0.41421356237]) / np.linalg.norm([1.0, 0.61803398875, 0.41421356237])
# Points within a tolerance in every coordinate are within this many tolerances along SWEEP (1.69 would do).
_SWEEP_REACH = float(np.sqrt(3.0))


def position_classes(points: np.ndarray, tolerance: float, apart: np.ndarray | None = None) -> np.ndarray:
    """For each point, the lowest index of the points it is welded to.

    Points within `tolerance` of each other in every coordinate are welded, and
    so, transitively, are their neighbours; the (k, 2) index pairs `apart` are
    not welded to each other directly (two ends of one short edge). Points are
    sorted along one direction; runs of exact duplicates are linked at once,
    and each point is compared only with the points after it within
    `tolerance` along that direction.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    if n < 2:
        return np.arange(n, dtype=np.int64)
    projected = points @ SWEEP
    order = np.argsort(projected)
    # Coordinates as columns: comparing rows with `all(axis=1)` or `max(axis=1)` is several times slower.
    columns, along = [points[:, k].take(order) for k in range(3)], projected[order]
    # Exact duplicates sort next to each other: link each to the one before, then sweep one of each run.
    same = functools.reduce(np.logical_and, [column[1:] == column[:-1] for column in columns])
    pairs_a, pairs_b = [order[:-1][same]], [order[1:][same]]
    runs = np.flatnonzero(np.concatenate([[True], ~same]))
    order, along, columns = order[runs], along[runs], [column[runs] for column in columns]
    for active, lag in sweep_pairs(along, tolerance):
        ahead = active + lag
        within = functools.reduce(
            np.logical_and, [np.abs(column[ahead] - column[active]) <= tolerance for column in columns]
        )
        close = active[within]
        pairs_a.append(order[close])
        pairs_b.append(order[close + lag])
    a, b = np.concatenate(pairs_a), np.concatenate(pairs_b)
    if apart is not None and len(apart) and len(a):
        apart = np.asarray(apart, dtype=np.int64).reshape(-1, 2)
        keep = ~np.isin(pair_keys(a, b, n), pair_keys(apart[:, 0], apart[:, 1], n))
        a, b = a[keep], b[keep]
    return connected_labels(n, a, b)


def sweep_pairs(along: np.ndarray, tolerance: float) -> Iterator[tuple[np.ndarray, int]]:
    """The candidates for welding points within `tolerance` in every coordinate, from their sorted values `along`
    SWEEP: lag by lag, each `i` whose (i, i + lag) lie close enough along it, until no pair is left."""
    reach = _SWEEP_REACH * tolerance
    active = np.arange(len(along) - 1)
    lag = 1
    while len(active):
        active = active[active + lag < len(along)]
        active = active[along[active + lag] - along[active] <= reach]
        if not len(active):
            return
        yield active, lag
        lag += 1


def connected_labels(count: int, a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """For each of `count` nodes, the lowest node of its connected component, the links being `a[k]-b[k]`."""
    if not count:
        return np.zeros(0, dtype=np.int64)
    components = connected_components(count, a, b)
    return components.starts[components.lowest_run][components.run]


@dataclass
class Components:
    """The connected components of nodes, as runs of consecutive nodes of one component.

    Components are numbered 0.. in the order of their lowest node (`roots`).
    """

    starts: np.ndarray  # the first node of each run, in order (intp)
    lowest_run: np.ndarray  # for each run, the lowest run of its component
    run: np.ndarray  # the run of each node

    @property
    def single(self) -> bool:
        """Whether every node is in one component."""
        return not self.lowest_run.any()

    @functools.cached_property
    def bounds(self) -> np.ndarray:
        """Where each run starts, with the node count at the end."""
        return np.append(self.starts, len(self.run))

    @functools.cached_property
    def run_sizes(self) -> np.ndarray:
        """The nodes in each run."""
        return np.diff(self.bounds)

    @functools.cached_property
    def _is_root(self) -> np.ndarray:
        return self.lowest_run == np.arange(len(self.lowest_run))

    @functools.cached_property
    def roots(self) -> np.ndarray:
        """The lowest node of each component."""
        return self.starts[self._is_root]

    @functools.cached_property
    def run_component(self) -> np.ndarray:
        """The component of each run."""
        return (np.cumsum(self._is_root) - 1)[self.lowest_run]

    def per_node(self) -> np.ndarray:
        """The component of each node."""
        return self.run_component[self.run]


def connected_components(count: int, a: ArrayLike, b: ArrayLike) -> Components:
    """The components of `count` >= 1 nodes linked by `a[k]-b[k]`.

    Links between consecutive nodes join runs of them at once, by a running count: a mesh numbers its
    vertices ring by ring or strip by strip, and a third of its edges are such links. The other links, as
    links between runs, mostly repeat the one before them (a ring's edges to the next ring): those are
    dropped, and the rest joined by `_hooked` (docs/speed.md has the figures).
    """
    a = np.asarray(a, dtype=np.intp).reshape(-1)  # intp: the gathers below then convert no index
    b = np.asarray(b, dtype=np.intp).reshape(-1)
    step = a - b
    consecutive = np.abs(step, out=step) == 1
    joined = np.zeros(count, dtype=bool)
    joined[np.minimum(a, b)[consecutive]] = True  # node i is linked to i + 1
    starts = np.ones(count, dtype=bool)
    np.logical_not(joined[:-1], out=starts[1:])
    run = np.cumsum(starts, dtype=np.intp)
    run -= 1
    first = np.flatnonzero(starts)  # runs are in node order, so lowest runs hold lowest nodes
    between = ~consecutive
    ra, rb = run[a[between]], run[b[between]]
    if len(ra) > 1:  # a link that repeats the one before it joins nothing more
        changed = np.empty(len(ra), dtype=bool)
        changed[0] = True
        np.not_equal(ra[1:], ra[:-1], out=changed[1:])
        changed[1:] |= rb[1:] != rb[:-1]
        ra, rb = ra[changed], rb[changed]
    return Components(first, _hooked(len(first), ra, rb), run)


def _hooked(count: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`connected_labels` of intp links: the higher root of each link is hooked onto the lower, then every
    node jumps to its pointer's pointer until all point at roots; a few rounds join any component."""
    label = np.arange(count, dtype=np.intp)
    while len(a):
        la, lb = label[a], label[b]
        differ = la != lb
        if not differ.all():
            if not differ.any():
                break
            a, b, la, lb = a[differ], b[differ], la[differ], lb[differ]
        np.minimum.at(label, np.maximum(la, lb), np.minimum(la, lb))
        while True:
            jumped = label[label]
            if (jumped == label).all():  # `np.array_equal` makes five numpy calls of it
                break
            label = jumped
    return label


__all__ = ["Components", "connected_components", "connected_labels", "position_classes", "sweep_pairs"]
