"""Where Voronoi cells lie, before any mesh is cut: each cell as a convex polytope, and a plan that shares cuts.

A cell's polytope is the mesh's bounding box clipped by the bisector planes of
its seed (moved toward it by margin / 2), kept as its vertices, each labelled
with the three planes through it: box faces are negative, a bisector is the
other seed's index. Two vertices sharing two labels span an edge, so a clip
only crosses those (vectorized over the vertex pairs). The polytope holds the
mesh's cell, which is what the plan needs.

The plan splits the seeds in two by the bisector of two neighbouring seeds a
and b, the one fewest other polytopes cross: one cut of the piece then gives
both sides, and a's and b's cells and every cell wholly on one side are built
from the smaller half. Cells that cross the plane are planned again, on the
piece before the cut. The polytopes only steer the plan; exactness does not
rest on them (`voronoi` checks each cell against the shared cuts it was built
from).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

BOX_GROWTH = 1e-3  # of the box's diagonal: the polytopes' box holds the mesh with room to spare
SIDE_CLEARANCE = 1e-9  # of the diagonal: a polytope this close to a plane counts as crossing it
IMBALANCE_WEIGHT = 0.25  # a split's cost per cell of imbalance, against one per crossing cell
CANDIDATE_PAIRS = 48  # bisectors tried per split, nearest the seeds' middle (bounds the work on many seeds)


@dataclass
class Polytope:
    """One seed's Voronoi cell in the box."""

    vertices: np.ndarray  # (n, 3), some repeated where a clip passed through a vertex
    neighbours: np.ndarray  # the seeds whose bisectors bound it


@dataclass
class Split:
    """Cut the piece by the bisector of seeds a and b: `upper` is built from a's side, `lower` from b's."""

    a: int
    b: int
    upper: Plan
    lower: Plan


@dataclass
class Plan:
    """What to build from one piece: cells clipped from it directly, a split of it in two, and a further
    plan for the cells that cross the split (from the same piece)."""

    cells: list[int] = field(default_factory=list)
    split: Split | None = None
    crossing: Plan | None = None


def cell_polytopes(
    seeds: np.ndarray, low: np.ndarray, high: np.ndarray, margin: float, spacing: float = 0.0
) -> list[Polytope]:
    """Each seed's Voronoi cell in the box `low`..`high` (no vertices when the cell is empty); seeds at most
    `spacing` apart are one seed, as the cells take them."""
    grow = BOX_GROWTH * float(np.linalg.norm(high - low)) + 1e-30
    low, high = low - grow, high + grow
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
    box = np.where(corners, high, low)
    box_labels = -1 - (2 * np.arange(3) + corners)  # -1/-2: x low/high, -3/-4: y, -5/-6: z
    polytopes = []
    for seed in seeds:
        offsets = seeds - seed
        distance = np.linalg.norm(offsets, axis=1)
        others = np.argsort(distance, kind="stable")
        others = others[distance[others] > spacing]
        normals = -offsets[others] / distance[others, None]
        reach = 0.5 * (distance[others] - margin)
        vertices, labels = box, box_labels
        while len(others) and len(vertices):
            relative = vertices - seed
            near = reach * reach < (relative**2).sum(axis=1).max()  # farther ones pass beyond it
            others, normals, reach = others[near], normals[near], reach[near]
            side = relative @ normals.T + reach
            cuts = side.min(axis=0) < 0  # a bisector the polytope lies wholly inside never cuts it later
            others, normals, reach, side = others[cuts], normals[cuts], reach[cuts], side[:, cuts]
            if len(others):  # the nearest seed's bisector first: it cuts the most away
                vertices, labels = _clip(vertices, labels, side[:, 0], int(others[0]))
                others, normals, reach = others[1:], normals[1:], reach[1:]
        polytopes.append(Polytope(vertices, np.unique(labels[labels >= 0])))
    return polytopes


def _clip(vertices: np.ndarray, labels: np.ndarray, side: np.ndarray, label: int) -> tuple[np.ndarray, np.ndarray]:
    """The polytope's part where `side` >= 0, its new vertices labelled with `label`."""
    keep = side >= 0
    kept, gone = keep.nonzero()[0], (~keep).nonzero()[0]
    same = labels[kept][:, None, :, None] == labels[gone][None, :, None, :]  # (kept, gone, 3, 3)
    u, w = np.nonzero(same.sum(axis=(2, 3)) == 2)  # edges from a kept vertex to a cut-away one
    shared = labels[kept[u]][same[u, w].any(axis=2)].reshape(-1, 2)
    su, sw = side[kept[u]], side[gone[w]]
    t = (su / (su - sw))[:, None]
    new = vertices[kept[u]] + t * (vertices[gone[w]] - vertices[kept[u]])
    new_labels = np.column_stack([shared, np.full(len(new), label)])
    return np.concatenate([vertices[kept], new]), np.concatenate([labels[kept], new_labels])


def plan(seeds: np.ndarray, polytopes: list[Polytope], members: list[int], size: float) -> Plan:
    """How to build the cells of `members` from one piece that holds them all."""
    live = [k for k in members if len(polytopes[k].vertices)]
    empty = [k for k in members if not len(polytopes[k].vertices)]  # found empty at once from any piece
    best = _best_split(seeds, polytopes, live, SIDE_CLEARANCE * size)
    if best is None:
        return Plan(sorted(empty + live))
    a, b, upper, lower, crossing = best
    split = Split(a, b, plan(seeds, polytopes, upper, size), plan(seeds, polytopes, lower, size))
    return Plan(empty, split, plan(seeds, polytopes, crossing, size) if crossing else None)


def _best_split(
    seeds: np.ndarray, polytopes: list[Polytope], live: list[int], clearance: float
) -> tuple[int, int, list[int], list[int], list[int]] | None:
    """(a, b, cells on a's side, on b's side, crossing) of the best bisector of two neighbours, or None."""
    if len(live) < 2:
        return None
    members = np.array(live)
    index = np.full(len(seeds), -1)
    index[members] = np.arange(len(members))
    pairs = np.array([(index[k], index[j]) for k in live for j in polytopes[k].neighbours if index[j] > index[k]])
    if not len(pairs):
        return None
    middle = np.median(seeds[members], axis=0)  # pairs about the middle split the most evenly
    nearest = np.linalg.norm(0.5 * (seeds[members[pairs[:, 0]]] + seeds[members[pairs[:, 1]]]) - middle, axis=1)
    pairs = pairs[np.argsort(nearest, kind="stable")[:CANDIDATE_PAIRS]]
    vertices = np.concatenate([polytopes[k].vertices for k in live])
    starts = np.cumsum([0] + [len(polytopes[k].vertices) for k in live[:-1]])
    a, b = members[pairs[:, 0]], members[pairs[:, 1]]
    normal = seeds[a] - seeds[b]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    side = vertices @ normal.T - (0.5 * (seeds[a] + seeds[b]) * normal).sum(axis=1)  # (vertices, pairs)
    upper = np.minimum.reduceat(side, starts, axis=0) > clearance  # (cells, pairs)
    lower = np.maximum.reduceat(side, starts, axis=0) < -clearance
    columns = np.arange(len(pairs))
    for ends, own, other in ((pairs[:, 0], upper, lower), (pairs[:, 1], lower, upper)):
        own[ends, columns], other[ends, columns] = True, False  # a's cell lies on a's side by definition
    crossing = ~(upper | lower)
    cost = crossing.sum(axis=0) + IMBALANCE_WEIGHT * np.abs(upper.sum(axis=0) - lower.sum(axis=0))
    k = int(np.argmin(cost))
    return int(a[k]), int(b[k]), *(members[mask[:, k]].tolist() for mask in (upper, lower, crossing))
