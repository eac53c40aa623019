"""Convex hulls for collision: reduced hull points, hull volumes and an approximate convex decomposition.

A rigid body's collision hull does not need every vertex: `reduced_hull_points`
keeps the support points of a fixed set of directions (a few hundred points),
whose hull is inscribed in the full hull and close to it. `convex_hull` is a
small quickhull for such point sets. `convex_parts` splits a concave mesh with
the project's own plane slicer until each part is close to its hull.
Measured accuracy and speed are in docs/collision.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..slice.slicer import slice_mesh
from .mass import volume_and_center
from .mesh_data import MeshData

HULL_DIRECTIONS = 256
MAX_HULL_POINTS = HULL_DIRECTIONS + 6  # the support points and the six axis extremes
# A mesh is concave when its hull's volume exceeds its own by more than this fraction of its own.
CONCAVITY = 0.15
# The concavity test uses a coarser hull: a quickhull step costs a fraction of a millisecond in numpy.
TEST_DIRECTIONS = 64
MAX_PARTS = 16
# Candidate points per octahedral direction cell: CELLS x CELLS cells.
_CELLS = 32
_SCORE_DIRECTIONS = 64
_SCORE_GRID = 10
_SCORE_SAMPLES = 1024
_SPLIT_OFFSETS = 5
# Quickhull: how many tolerances a point may be above a face of its hull, and the joggles to try when one is.
_SLACK = 4.0
_JOGGLE = 10.0
_JOGGLE_ATTEMPTS = 3
_FINE = 64 * float(np.finfo(np.float64).eps)  # a joggled hull's tolerance, relative to its largest coordinate


@dataclass(frozen=True)
class ConvexHull:
    """A convex polytope: its vertices and outward-wound triangles indexing them.

    `tolerance` is how far one of the points it was made of may be outside it:
    four times their tolerance (see `convex_hull`), about 20 times when they
    had to be joggled.
    """

    vertices: np.ndarray  # (V, 3)
    triangles: np.ndarray  # (T, 3); empty when the points are flat, collinear or fewer than four
    tolerance: float = 0.0

    @property
    def volume(self) -> float:
        if len(self.triangles) == 0:
            return 0.0
        a, b, c = (self.vertices[self.triangles[:, k]] - self.vertices[0] for k in range(3))
        return float(np.einsum("ij,ij->", a, np.cross(b, c))) / 6.0

    def signed_distances(self, points: np.ndarray) -> np.ndarray:
        """For each point, its largest distance above a face plane: <= 0 inside the hull."""
        normals, offsets = _planes(self.vertices, self.triangles)
        return (np.asarray(points, dtype=np.float64) @ normals.T - offsets).max(axis=1)


@lru_cache(maxsize=8)
def fibonacci_directions(count: int) -> np.ndarray:
    """`count` unit vectors spread evenly over the sphere (a Fibonacci lattice), always the same ones (read-only)."""
    if count < 4:
        raise ValueError(f"need at least 4 directions, got {count}")
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (1.0 + np.sqrt(5.0)) * i
    directions = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    directions.flags.writeable = False
    return directions


def reduced_hull_points(points: np.ndarray, directions: int = HULL_DIRECTIONS) -> np.ndarray:
    """At most `directions` + 6 of `points` whose convex hull is inscribed in, and close to, theirs.

    The points are first whitened along their principal axes (an affine map keeps
    hull vertices), so thin or tilted shapes are sampled as evenly as round ones.
    Each octahedral direction cell from the centre keeps its farthest point, which
    leaves about a thousand candidates in linear time; the result is the support
    point of each of `directions` fixed Fibonacci directions among those, plus the
    extreme points along the points' own axes (a piece lying as its source stood
    keeps its true lowest point).
    """
    return _support_points(points, (directions,))[0]


def _support_points(points: np.ndarray, counts: tuple[int, ...]) -> list[np.ndarray]:
    """`reduced_hull_points` for several direction counts, finding the candidates once."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) <= 4:
        return [points.copy() for _ in counts]
    frame, extremes = _whitened(points)
    candidates = _farthest_per_cell(frame)
    reduced = []
    for count in counts:
        support = (fibonacci_directions(count) @ frame[:, candidates]).argmax(axis=1)
        reduced.append(points[np.unique(np.concatenate([candidates[support], extremes]))])
    return reduced


def convex_hull(points: np.ndarray) -> ConvexHull:
    """The convex hull of a few hundred points by quickhull (farthest point first).

    Points within the set's tolerance (a billionth of its size, or its
    coordinates' rounding) of a face count as on it, so coplanar points (a
    box's faces, a cut piece's cap) add no slivers. The vertices are input
    points, unless rounding made the hull fail and it was made of the points
    joggled. Flat, collinear or too few points give a hull without triangles.
    Why each measure is needed is in docs/collision.md.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 4 or not np.isfinite(points).all():
        return ConvexHull(points.copy(), np.zeros((0, 3), np.int64))
    origin = points.mean(axis=0)
    local = points - origin
    eps = _tolerance(points)
    simplex = _initial_simplex(local, eps)
    if simplex is None:
        return ConvexHull(points.copy(), np.zeros((0, 3), np.int64))
    triangles, corners, slack = _hull_triangles(local, simplex, eps)
    used, inverse = np.unique(triangles, return_inverse=True)
    vertices = points[used] if corners is local else corners[used] + origin
    return ConvexHull(vertices, inverse.reshape(-1, 3), slack)


def _tolerance(points: np.ndarray) -> float:
    """How close to a hull face a point counts as on it: a billionth of the set's size, or its rounding if larger.

    Float32 coordinates (Blender's, also once converted to float64) are off
    their true plane by up to half a float32 step.
    """
    single = bool((points.astype(np.float32) == points).all())
    rounding = float(np.finfo(np.float32 if single else np.float64).eps) * float(np.abs(points).max())
    return max(1e-9 * float(np.ptp(points, axis=0).max()), 4.0 * rounding, 1e-300)


def hull_volume(points: np.ndarray) -> float:
    """Volume of the convex hull of `points` (0 for flat or fewer than four points)."""
    return convex_hull(points).volume


def concavity(mesh: MeshData) -> float:
    """How far a closed mesh is from convex: (volume of its test hull - its volume) / its volume; 0 for a sheet.

    The test hull is inscribed in the true one (TEST_DIRECTIONS support points),
    so a round convex mesh measures slightly below 0.
    """
    return _Part.of(mesh, TEST_DIRECTIONS).concavity


def convex_parts(
    mesh: MeshData,
    *,
    max_concavity: float = CONCAVITY,
    max_parts: int = MAX_PARTS,
    directions: int = HULL_DIRECTIONS,
) -> list[np.ndarray]:
    """An approximate convex decomposition of a closed mesh: one reduced hull point set per part.

    A convex mesh (concavity at most `max_concavity`) is one part. Otherwise the
    part whose hull has the most volume to spare is cut, again and again, by the
    plane across one of its axes or principal axes (at its vertices' coordinates
    or at sixths of its extent) that leaves the least hull volume on the two sides, until every part is within
    `max_concavity` or there are `max_parts`. Cuts are capped with `slice_mesh`, so
    each part stays closed and keeps a true volume. A mesh without volume (a sheet)
    is one part.
    """
    if max_parts < 1:
        raise ValueError(f"max_parts must be at least 1, got {max_parts}")
    if not (np.isfinite(max_concavity) and max_concavity >= 0.0):
        raise ValueError(f"max_concavity must be a non-negative number, got {max_concavity!r}")
    parts = [_Part.of(mesh, directions)]
    while len(parts) < max_parts:
        worst = max(range(len(parts)), key=lambda i: parts[i].spare)
        if parts[worst].concavity <= max_concavity:
            break
        halves = _split(parts[worst].mesh, directions)
        if halves is None:
            break
        parts[worst : worst + 1] = halves
    return [part.hull_points for part in parts]


# -- decomposition -----------------------------------------------------------


@dataclass
class _Part:
    mesh: MeshData
    hull_points: np.ndarray
    volume: float
    hull_volume: float

    @classmethod
    def of(cls, mesh: MeshData, directions: int) -> _Part:
        test_points, points = _support_points(mesh.positions, (TEST_DIRECTIONS, directions))
        return cls(mesh, points, abs(volume_and_center(mesh)[0]), hull_volume(test_points))

    @property
    def spare(self) -> float:
        return self.hull_volume - self.volume

    @property
    def concavity(self) -> float:
        return self.spare / self.volume if self.volume > 0.0 else 0.0


def _split(mesh: MeshData, directions: int) -> list[_Part] | None:
    """The mesh cut in two by its best candidate plane, or None when no plane leaves two solid parts.

    Candidates are scored in the mesh's principal frame, where the box-like parts
    of a tilted piece are axis-aligned and their support planes are exact.
    """
    positions = mesh.positions.astype(np.float64)
    centered = positions - positions.mean(axis=0)
    _values, axes = np.linalg.eigh(centered.T @ centered)
    frame = positions @ axes
    samples = frame[_sample(len(frame))]
    edge_points = frame[mesh.edges[_sample(len(mesh.edges))]]
    eps = 1e-9 * float(np.ptp(samples, axis=0).max())
    best = None
    for normal in _split_normals(axes):
        sample_heights, edge_heights = samples @ normal, edge_points @ normal
        for offset in _split_offsets(frame @ normal):
            score = _split_score(samples, edge_points, sample_heights - offset, edge_heights - offset, eps)
            if best is None or score < best[0]:
                best = (score, normal, offset)
    if best is None:
        return None
    _score, normal, offset = best
    world_normal = axes @ normal
    result = slice_mesh(mesh, world_normal * offset, world_normal)
    if result.missed:
        return None
    halves = [_Part.of(half, directions) for half in (result.upper, result.lower)]
    if min(h.volume for h in halves) <= 0.0:
        return None
    return halves


def _split_normals(axes: np.ndarray) -> list[np.ndarray]:
    """In the principal frame `axes`: its own axes, and the mesh's axes where they differ from those."""
    normals = list(np.eye(3))
    for local in axes:  # row k of `axes` is the mesh's axis k in the principal frame
        if np.abs(local).max() < 0.999:
            normals.append(local)
    return normals


def _sample(count: int) -> np.ndarray:
    """Up to _SCORE_SAMPLES indices below `count`, the same ones every run (a stride would alias with grids)."""
    if count <= _SCORE_SAMPLES:
        return np.arange(count)
    return np.random.default_rng(0).choice(count, _SCORE_SAMPLES, replace=False)


def _split_offsets(coords: np.ndarray) -> np.ndarray:
    """Where to try cutting along one axis: at the distinct vertex coordinates when there are few, else sixths.

    Coordinates a millionth of the extent apart count as one: a tilted box's
    corners are not exactly level after rotation.
    """
    lo, hi = float(coords.min()), float(coords.max())
    if hi - lo <= 0.0:
        return np.zeros(0)
    levels = np.unique(np.round((coords - lo) / (hi - lo) * 1e6))
    inner = lo + (hi - lo) * levels[(levels > 1e3) & (levels < 1e6 - 1e3)] / 1e6
    if 0 < len(inner) <= _SPLIT_OFFSETS:
        return inner
    return lo + (hi - lo) * np.arange(1, _SPLIT_OFFSETS + 1) / (_SPLIT_OFFSETS + 1)


def _split_score(
    samples: np.ndarray, edge_points: np.ndarray, heights: np.ndarray, edge_heights: np.ndarray, eps: float
) -> float:
    """Hull volume left on the two sides of a cut, estimated from sample vertices and where sampled edges cross.

    `heights` and `edge_heights` are the samples' and the edges' ends' heights
    above the plane. Vertices on the plane (within `eps`) belong to a side only
    through an edge into it, as in the cut itself: the far tip of a channel's
    arm lying on the plane must not stretch the other side's hull across the
    channel.
    """
    total = 0.0
    for sign in (1.0, -1.0):
        above, edge_above = sign * heights, sign * edge_heights
        into = (edge_above[:, 0] > eps) != (edge_above[:, 1] > eps)
        ha, hb = edge_above[into, 0], edge_above[into, 1]
        a, b = edge_points[into, 0], edge_points[into, 1]
        on_plane = a + (ha / (ha - hb))[:, None] * (b - a)
        total += _outer_volume(np.concatenate([samples[above > eps], on_plane]))
    return total


def _outer_volume(points: np.ndarray) -> float:
    """Volume of the polytope bounded by the support planes of fixed directions, counted on a grid.

    A quickhull per candidate plane would cost tens of milliseconds; this costs
    well under one. The directions include the axes, so a part that is a box in
    the frame the points are given in is measured exactly but for the grid.
    """
    if len(points) < 4:
        return 0.0
    directions = _score_directions()
    support = (points @ directions.T).max(axis=0)
    lo, hi = points.min(axis=0), points.max(axis=0)
    grid = lo + (hi - lo) * _unit_grid()
    inside = (grid @ directions.T <= support).all(axis=1)
    return float(inside.mean() * np.prod(hi - lo))


@lru_cache(maxsize=1)
def _score_directions() -> np.ndarray:
    return np.concatenate([fibonacci_directions(_SCORE_DIRECTIONS), np.eye(3), -np.eye(3)])


@lru_cache(maxsize=1)
def _unit_grid() -> np.ndarray:
    ticks = (np.arange(_SCORE_GRID) + 0.5) / _SCORE_GRID
    return np.stack(np.meshgrid(ticks, ticks, ticks, indexing="ij"), axis=-1).reshape(-1, 3)


# -- reduction ---------------------------------------------------------------


def _whitened(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points as (3, N) rows in their principal axes, each axis scaled to [-1, 1] (flat axes left unscaled),
    and the indices of the lowest and highest point along each of the points' own axes.

    Rows, not (N, 3) columns: numpy reduces contiguous rows several times faster.
    """
    rows = np.array(points.T, dtype=np.float64, order="C")
    extremes = np.concatenate([rows.argmin(axis=1), rows.argmax(axis=1)])
    rows -= rows.mean(axis=1)[:, None]
    _values, axes = np.linalg.eigh(rows @ rows.T)
    frame = axes.T @ rows
    half = np.maximum(frame.max(axis=1), -frame.min(axis=1))
    largest = float(half.max())
    if largest > 0.0:
        frame /= np.where(half > 1e-9 * largest, half, largest)[:, None]
    return frame, extremes


def _farthest_per_cell(frame: np.ndarray) -> np.ndarray:
    """Indices of the point farthest from the centre in each octahedral direction cell (one per cell)."""
    x, y, z = frame
    radius = np.sqrt(x * x + y * y + z * z)
    scale = 1.0 / np.maximum(np.abs(x) + np.abs(y) + np.abs(z), 1e-300)
    qx, qy = x * scale, y * scale
    below = z < 0.0
    # The lower half of the octahedron folds out over the square's corners.
    fx = (1.0 - np.abs(qy[below])) * np.where(qx[below] >= 0.0, 1.0, -1.0)
    fy = (1.0 - np.abs(qx[below])) * np.where(qy[below] >= 0.0, 1.0, -1.0)
    qx[below], qy[below] = fx, fy
    ix = np.clip(((qx + 1.0) * (0.5 * _CELLS)).astype(np.int64), 0, _CELLS - 1)
    iy = np.clip(((qy + 1.0) * (0.5 * _CELLS)).astype(np.int64), 0, _CELLS - 1)
    cell = ix * _CELLS + iy
    farthest = np.full(_CELLS * _CELLS, -1.0)
    np.maximum.at(farthest, cell, radius)
    tied = np.flatnonzero(radius >= farthest[cell])  # on a round mesh whole rings tie
    return tied[np.unique(cell[tied], return_index=True)[1]]


# -- quickhull ---------------------------------------------------------------


def _planes(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a, b, c = (points[triangles[:, k]] for k in range(3))
    normals = _cross(b - a, c - a)
    normals /= np.maximum(np.sqrt(np.einsum("ij,ij->i", normals, normals)), 1e-300)[:, None]
    return normals, np.einsum("ij,ij->i", normals, a)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    # np.cross costs more than the product itself on the short arrays of one quickhull step.
    return np.stack(
        [
            u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1],
            u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
            u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0],
        ],
        axis=1,
    )


def _initial_simplex(points: np.ndarray, eps: float) -> np.ndarray | None:
    """Four points spanning a tetrahedron (the widest of the axis extremes first), or None when flat."""
    extremes = np.concatenate([points.argmin(axis=0), points.argmax(axis=0)])
    gaps = np.linalg.norm(points[extremes][:, None] - points[extremes][None], axis=2)
    i, j = np.unravel_index(gaps.argmax(), gaps.shape)
    a, b = extremes[i], extremes[j]
    if gaps[i, j] <= eps:
        return None
    line = (points[b] - points[a]) / gaps[i, j]
    offsets = points - points[a]
    c = int(np.linalg.norm(np.cross(offsets, line), axis=1).argmax())
    normal = np.cross(line, points[c] - points[a])
    length = np.linalg.norm(normal)
    if length <= eps * gaps[i, j]:
        return None
    heights = offsets @ (normal / length)
    d = int(np.abs(heights).argmax())
    if abs(heights[d]) <= eps:
        return None
    return np.array([a, b, c, d])


def _hull_triangles(points: np.ndarray, simplex: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The hull's triangles, the points they index (`points`, or the points joggled) and how far a point may be out.

    A hull is kept when no point is more than _SLACK x its tolerance above a
    face. When one is, or a step was refused, the hull is made again from the
    points joggled (as qhull's QJ option does) by up to _JOGGLE x `eps`, ten
    times more each time, so that no four are coplanar but by chance.
    """
    rng = np.random.default_rng(0)
    moved, joggle, step = points, 0.0, eps
    for attempt in range(_JOGGLE_ATTEMPTS + 1):
        try:
            triangles = _QuickHull(moved, simplex, step).run()
            normals, offsets = _planes(moved, triangles)
            slack = _SLACK * step + 2.0 * joggle
            if (points @ normals.T - offsets).max() <= slack:
                return triangles, moved, slack
        except _Degenerate:
            pass
        joggle = _JOGGLE * 10.0**attempt * eps
        moved = points + rng.uniform(-joggle, joggle, points.shape)
        # Joggled points are coplanar only by chance, so only float64 rounding is tolerated: a thick plane would
        # leave dents that thin faces turn into large errors.
        step = _FINE * float(np.abs(moved).max())
    raise RuntimeError(f"no convex hull of {len(points)} points, even joggled by {joggle:.3g}")


class _Degenerate(Exception):
    """A step would break the surface: the faces an eye sees are not a disk, or it is on a horizon edge's line."""


class _QuickHull:
    """Incremental hull state: triangles with their planes, in arrays that grow, and each point's face.

    A dead face keeps its row with an infinite offset, so no point is ever above
    it; a point inside the hull so far has height -inf. A step is a dozen numpy
    calls: with a few hundred points their overhead, not arithmetic, is the cost.
    """

    def __init__(self, points: np.ndarray, simplex: np.ndarray, eps: float) -> None:
        self.points, self.eps = points, eps
        a, b, c, d = simplex
        faces = np.array([[a, b, c], [a, c, d], [a, d, b], [b, d, c]])
        normals, offsets = _planes(points, faces)
        inward = normals @ points[simplex].mean(axis=0) - offsets > 0.0
        faces[inward] = faces[inward][:, ::-1]
        capacity = 4 * len(points) + 16
        self.faces = np.zeros((capacity, 3), np.int64)
        self.normals = np.zeros((capacity, 3))
        self.offsets = np.full(capacity, np.inf)
        self.count = 0
        self._append(faces)
        self.owner = np.full(len(points), -1)
        self.height = np.full(len(points), -np.inf)
        outside = np.ones(len(points), bool)
        outside[simplex] = False
        self._assign(np.flatnonzero(outside))

    def _append(self, faces: np.ndarray, planes: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        end = self.count + len(faces)
        if end > len(self.faces):  # grow, keeping face indices (points refer to them)
            for name, fill in (("faces", 0), ("normals", 0.0), ("offsets", np.inf)):
                array = getattr(self, name)
                grown = np.full((2 * end, *array.shape[1:]), fill, array.dtype)
                grown[: self.count] = array[: self.count]
                setattr(self, name, grown)
        self.faces[self.count : end] = faces
        self.normals[self.count : end], self.offsets[self.count : end] = planes or _planes(self.points, faces)
        self.count = end

    def _assign(self, candidates: np.ndarray) -> None:
        """Give each candidate the face it is highest above, or height -inf when it is inside every face."""
        heights = self.points[candidates] @ self.normals[: self.count].T - self.offsets[: self.count]
        best = heights.argmax(axis=1)
        top = heights[np.arange(len(candidates)), best]
        self.owner[candidates] = best
        self.height[candidates] = np.where(top > self.eps, top, -np.inf)

    def run(self) -> np.ndarray:
        while True:
            eye = int(self.height.argmax())
            if self.height[eye] == -np.inf:
                n = self.count
                return self.faces[:n][self.offsets[:n] < np.inf]
            self._add(eye)

    def _add(self, eye: int) -> None:
        n = self.count
        heights = self.normals[:n] @ self.points[eye] - self.offsets[:n]
        region = self._visible(int(self.owner[eye]), np.flatnonzero(heights > -self.eps))
        horizon = np.array(_horizon(self.faces[region].tolist()), dtype=np.int64)
        a, b = self.points[horizon[:, 0]], self.points[horizon[:, 1]]
        normals = _cross(b - a, self.points[eye] - a)
        lengths = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        # The length is |ab| times the eye's distance from the edge's line.
        if (lengths <= self.eps * np.sqrt(np.einsum("ij,ij->i", b - a, b - a))).any():
            raise _Degenerate  # the eye is on the line of a horizon edge: its new face has no plane
        normals /= lengths[:, None]
        visible = np.zeros(n, bool)
        visible[region] = True
        self.offsets[:n][visible] = np.inf
        self.height[eye] = -np.inf
        moved = np.flatnonzero((self.height > -np.inf) & visible[self.owner])
        offsets = np.einsum("ij,ij->i", normals, a)
        self._append(np.column_stack([horizon, np.full(len(horizon), eye)]), (normals, offsets))
        if len(moved):
            self._assign(moved)

    def _visible(self, top: int, above: np.ndarray) -> list[int]:
        """The faces in `above` (the eye is not more than eps below them) reached from `top` across edges.

        Faces the eye is nearly level with go too: on a box's face, the sign of
        its height would be rounding. Such a face can touch the others at a
        corner only, and taking it would pinch the horizon (the bug this fixed:
        737 float32 points of a cut sphere gave 65k triangles and 1,300 times
        the hull's volume).
        """
        across = {}
        for face, (a, b, c) in zip(above.tolist(), self.faces[above].tolist()):
            across[b, a] = across[c, b] = across[a, c] = face
        region, stack = {top}, [top]
        while stack:
            a, b, c = self.faces[stack.pop()].tolist()
            for edge in ((a, b), (b, c), (c, a)):
                face = across.get(edge)
                if face is not None and face not in region:
                    region.add(face)
                    stack.append(face)
        return list(region)


def _horizon(region: list[list[int]]) -> list[tuple[int, int]]:
    """The edges around a region of faces, which must be one loop through distinct corners."""
    edges = {edge for a, b, c in region for edge in ((a, b), (b, c), (c, a))}
    # An edge of the region is on its horizon when its reverse is not in the region.
    rim = [(a, b) for a, b in edges if (b, a) not in edges]
    following = dict(rim)
    start = rim[0][0]
    corner, steps = following[start], 1
    while corner != start and corner in following and steps < len(rim):
        corner, steps = following[corner], steps + 1
    if len(following) != len(rim) or corner != start or steps != len(rim):
        raise _Degenerate  # a corner starts two rim edges, or the rim is more than one loop
    return rim
