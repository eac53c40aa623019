"""A reference convex hull for tests: a quickhull in numpy, farthest point first.

The add-on builds hulls with Blender's `bmesh.ops.convex_hull` (`blade_slice.physics.hulls`); this one is
here to check the core's hull-based logic without Blender. Why each robustness measure is needed is in
docs/collision.md ("Reference hull").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# How many tolerances a point may be above a face of its hull, and the joggles to try when one is.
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
    sources: np.ndarray | None = None  # (V,): the input point each vertex is (or was joggled from)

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
    return ConvexHull(vertices, inverse.reshape(-1, 3), slack, used)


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
        corner only, and taking it would pinch the horizon (docs/collision.md).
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


def hull_triangles(points: np.ndarray) -> np.ndarray:
    """The hull's triangles as indices into `points`, as `core.mesh.convex.HullTriangles`."""
    hull = convex_hull(points)
    if not len(hull.triangles) or hull.sources is None:
        return np.zeros((0, 3), np.int64)
    return hull.sources[hull.triangles]


def hull_planes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hull's faces as planes n . x <= offset (outward unit normals), as `core.mesh.convex.HullPlanes`."""
    hull = convex_hull(points)
    if not len(hull.triangles):
        return np.zeros((0, 3)), np.zeros(0)
    return _planes(hull.vertices, hull.triangles)
