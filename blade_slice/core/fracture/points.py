"""Seed points for Voronoi cells: random in a mesh's volume, clustered near a point, with noise, exactly N.

Point sources that need Blender (particles, grease pencil strokes) are read on
the Blender side and come here as arrays of points.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ..mesh.mass import fan_vertices
from ..mesh.mesh_data import MeshData

# A fixed oblique ray direction: rays along it rarely graze an edge or a vertex of a modelled mesh.
_RAY = np.array([0.2718281828, 0.1414213562, 1.0]) / np.linalg.norm([0.2718281828, 0.1414213562, 1.0])
_CHUNK = 2_000_000  # point-triangle pairs per array pass of the inside test
_MAX_ROUNDS = 64  # rejection rounds before giving up on a mesh that holds almost no volume


def is_closed(mesh: MeshData) -> bool:
    """Every edge between exactly two faces: the mesh bounds a volume, so "inside" means something."""
    if not mesh.num_faces:
        return False
    return bool((np.bincount(mesh.corner_edges, minlength=mesh.num_edges) == 2).all())


def inside(mesh: MeshData, points: np.ndarray) -> np.ndarray:
    """For each point, whether it lies inside the closed `mesh` (ray parity along one fixed direction)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    a, b, c = (mesh.positions[v].astype(np.float64) for v in fan_vertices(mesh))
    # Rotate so the ray is +z; then a crossing is a 2D point-in-triangle test and a height test.
    basis = _ray_basis()
    a, b, c, p = a @ basis, b @ basis, c @ basis, points @ basis
    lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
    crossings = np.zeros(len(p), dtype=np.int64)
    rows = max(1, _CHUNK // max(len(a), 1))
    for start in range(0, len(p), rows):
        q = p[start : start + rows]
        near = (
            (q[:, None, 0] >= lo[None, :, 0])
            & (q[:, None, 0] <= hi[None, :, 0])
            & (q[:, None, 1] >= lo[None, :, 1])
            & (q[:, None, 1] <= hi[None, :, 1])
            & (q[:, None, 2] <= hi[None, :, 2])
        )
        point_index, triangle = np.nonzero(near)
        if not len(triangle):
            continue
        hit = _crosses(q[point_index], a[triangle], b[triangle], c[triangle])
        crossings[start : start + rows] += np.bincount(point_index[hit], minlength=len(q))
    return crossings % 2 == 1


def random_in_volume(mesh: MeshData, count: int, rng: np.random.Generator) -> np.ndarray:
    """`count` points spread uniformly through the volume of a closed `mesh`, or its bounding box otherwise."""
    lo, hi = mesh.positions.min(axis=0).astype(np.float64), mesh.positions.max(axis=0).astype(np.float64)
    if not is_closed(mesh):
        return rng.uniform(lo, hi, size=(count, 3))
    return _rejected(mesh, count, lambda n: rng.uniform(lo, hi, size=(n, 3)))


def near_point(
    mesh: MeshData, center: ArrayLike, count: int, radius: float, rng: np.random.Generator, within: bool = True
) -> np.ndarray:
    """`count` points concentrated about `center` (normal spread, `radius` its standard deviation); with
    `within`, only points inside the closed `mesh` (or its bounding box) are kept."""
    center = np.asarray(center, dtype=np.float64).reshape(3)
    draw = lambda n: center + rng.normal(scale=radius, size=(n, 3))  # noqa: E731
    if not within:
        return draw(count)
    if is_closed(mesh):
        return _rejected(mesh, count, draw)
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    return _kept(count, draw, lambda p: ((p >= lo) & (p <= hi)).all(axis=1))


def with_noise(points: np.ndarray, amount: float, scale: float, rng: np.random.Generator) -> np.ndarray:
    """The points each moved by a random offset of up to `amount` times `scale` (the mesh's size) per axis."""
    if amount <= 0:
        return np.asarray(points, dtype=np.float64)
    return points + rng.uniform(-1.0, 1.0, size=np.shape(points)) * (amount * scale)


def pick(points: np.ndarray, count: int, rng: np.random.Generator, spacing: float = 0.0) -> np.ndarray:
    """`count` distinct points drawn from `points` (all of them, in a seeded order, when there are fewer).

    Points closer than `spacing` in every coordinate count as one: two seeds
    at one place have no bisector between them.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not len(points):
        return points
    if spacing > 0:
        cells = np.floor(points / spacing).astype(np.int64)
        _, first = np.unique(cells, axis=0, return_index=True)
    else:
        _, first = np.unique(points, axis=0, return_index=True)
    distinct = points[np.sort(first)]
    chosen = rng.permutation(len(distinct))[:count]
    return distinct[np.sort(chosen)]


def _rejected(mesh: MeshData, count: int, draw: Callable[[int], np.ndarray]) -> np.ndarray:
    return _kept(count, draw, lambda points: inside(mesh, points))


def _kept(count: int, draw: Callable[[int], np.ndarray], keep: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """`count` points from `draw(n)` that `keep` accepts, drawn in growing batches (seeded: same draws, same points)."""
    found: list[np.ndarray] = []
    have, batch = 0, max(count, 16)
    for _ in range(_MAX_ROUNDS):
        candidates = draw(batch)
        accepted = candidates[keep(candidates)]
        found.append(accepted)
        have += len(accepted)
        if have >= count:
            return np.concatenate(found)[:count]
        batch = min(4 * batch, 1_000_000)
    raise ValueError(f"found only {have} of {count} points inside the mesh: it encloses almost no volume")


def _ray_basis() -> np.ndarray:
    """Columns: two axes across the ray, then the ray (an orthonormal basis, so p @ basis rotates p)."""
    helper = np.array([1.0, 0.0, 0.0])
    u = np.cross(_RAY, helper)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(_RAY, u), _RAY], axis=1)


def _crosses(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Whether the +z ray from each p passes through triangle (a, b, c) (rotated coordinates)."""
    d1 = (b[:, 0] - a[:, 0]) * (p[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[:, 0] - a[:, 0])
    d2 = (c[:, 0] - b[:, 0]) * (p[:, 1] - b[:, 1]) - (c[:, 1] - b[:, 1]) * (p[:, 0] - b[:, 0])
    d3 = (a[:, 0] - c[:, 0]) * (p[:, 1] - c[:, 1]) - (a[:, 1] - c[:, 1]) * (p[:, 0] - c[:, 0])
    within = ((d1 > 0) & (d2 > 0) & (d3 > 0)) | ((d1 < 0) & (d2 < 0) & (d3 < 0))
    area = d1 + d2 + d3  # twice the signed area of the projected triangle
    safe = np.where(area == 0, 1.0, area)
    height = (d2 * a[:, 2] + d3 * b[:, 2] + d1 * c[:, 2]) / safe  # barycentric weights: d2 for a, d3 for b, d1 for c
    return within & (height > p[:, 2])
