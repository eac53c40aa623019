"""Convex hulls for collision and mass: reduced hull points, an approximate convex decomposition, body volumes.

A rigid body's collision hull does not need every vertex: `reduced_hull_points`
keeps the support points of a fixed set of directions (a few hundred points),
whose hull is inscribed in the full hull and close to it; `enclosing_hull_points`
pushes that hull's faces out until it holds every vertex. `convex_parts` splits
a concave mesh with the project's own plane slicer until each part is close to
its hull. The hulls' volumes and faces come from the caller (`HullVolume`,
`HullTriangles`): Blender's `bmesh.ops.convex_hull` in the add-on, a reference
quickhull in the tests.
Measured accuracy and speed are in docs/collision.md.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..slice.slicer import slice_mesh
from .mass import column_ranges, is_closed, volume_and_center
from .mesh_data import MeshData

# The volume of the convex hull of (N, 3) points, 0 when they are flat or fewer than four.
HullVolume = Callable[[np.ndarray], float]
# The triangles of the convex hull of (N, 3) points: (F, 3) indices into them, wound either way; none when the points
# are flat or fewer than four.
HullTriangles = Callable[[np.ndarray], np.ndarray]

HULL_DIRECTIONS = 256
MAX_HULL_POINTS = HULL_DIRECTIONS + 6  # the support points and the six axis extremes
# An enclosing hull starts from more points: its corners are those points moved out, so their count sets its fit.
ENCLOSING_DIRECTIONS = 512
# A mesh is concave when its hull's volume exceeds its own by more than this fraction of its own.
CONCAVITY = 0.15
# A piece's share of its source's hull (`hull_halves`) may hold this fraction more than the piece's own volume;
# looser, the piece gets an enclosing hull of its own, which holds 1.007-1.015 of a round piece: pieces lie as
# close to the ground as their fit lets them (docs/collision.md, "Hulls handed down").
INHERITED_FIT = 0.015
# The concavity test and open pieces' volumes use a coarser hull: a quarter of the points, a fifth of the cost.
TEST_DIRECTIONS = 64
MAX_PARTS = 16
# Candidate points per octahedral direction cell: CELLS x CELLS cells.
_CELLS = 32
_SCORE_DIRECTIONS = 32
_SCORE_GRID = 6
_SCORE_SAMPLES = 1024
_SPLIT_OFFSETS = 5
_HEIGHT_BLOCK = 1 << 18  # heights per block in `_heights_max` (1 MB in float32)
_CELL_POINTS = 512  # `_farthest_along`: points per grid cell, about (256: 1.05-1.3x the time at 10-68k points)
_GROUPED_FROM = 8  # `_farthest_along`: fewer cells' worth of points (4,096) are read in one pass
_COARSE_GRID = 16  # `_Cells.of`: divisions per axis of the grid that measures how the points fill space
_COARSE_SAMPLE = 16384  # `_Cells.of`: about this many points measure it
_FINEST_GRID = 1000  # and at most this many (the cell's key must fit an int32)
_PUSH_FLOOR = 1e-5  # `_pushed_out`: smaller pushes (of the size) are rounding
_HELD_VOLUME = 1e-6  # `inherited_hull_fits`: a hull holding a mesh may measure this fraction less, by rounding
_SAME_PLANE = 0.02  # `_pushed_out`: faces whose normals are closer (radians) count as one
_SPREAD_ANGLE = 0.3  # `_pushed_out`: radians over which a face's push fades for its neighbours
_CORNER_REACH = 5.0  # `_pushed_out`: how far out, in the largest push, a corner may end up
_HEIGHT_ROUNDING = 1e-6  # `_pushed_out`: bounds a float32 height's error, in the points' largest coordinate
_HELD_AREA = 0.01  # `_pushed_out`: faces held without a push matter above this share of the hull's area
# `spans_volume`: points are flat when their thinnest spread is this fraction of their widest or less.
_FLAT = 1e-6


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
    """`reduced_hull_points` for several direction counts, finding the candidates once; float64 points.

    float32 `points` (a mesh's positions) are read as they are: converting them first would copy them all."""
    points = _as_points(points)
    if len(points) <= 4:
        return [points.astype(np.float64) for _ in counts]
    frame, extremes = _whitened(points)
    candidates = _farthest_per_cell(frame)
    # Any candidate is a hull vertex, so float32's rounding can only pick another near its direction's support.
    rows = frame[:, candidates].astype(np.float32)
    reduced = []
    for count in counts:
        support = _product(fibonacci_directions(count).astype(np.float32), rows).argmax(axis=1)
        reduced.append(np.asarray(points[np.unique(np.concatenate([candidates[support], extremes]))], np.float64))
    return reduced


def _as_points(points: np.ndarray) -> np.ndarray:
    """(N, 3) rows of float32 or float64 (anything else as float64)."""
    points = np.asarray(points)
    if points.dtype not in (np.float32, np.float64):
        points = points.astype(np.float64)
    return points.reshape(-1, 3)


def enclosing_hull_points(
    points: np.ndarray, hull_triangles: HullTriangles, directions: int = ENCLOSING_DIRECTIONS
) -> np.ndarray:
    """The corners of a hull close to that of `points` that holds them all: the reduced hull
    (`reduced_hull_points`) pushed out until it holds every point.

    A reduced hull is inscribed: a round piece's side lies inside it by the
    hull's sagitta and sinks that far into what it rests on. Faces that hold
    points already (a cut's cap, a box's sides) stay where they are, so two
    halves of a cut still meet at the cap.
    """
    points = _as_points(points)
    reduced = reduced_hull_points(points, directions)
    return _pushed_out(reduced, _planes(reduced, hull_triangles(reduced)), points, hull_triangles)


def _pushed_out(
    reduced: np.ndarray, planes: _HullPlanes, points: np.ndarray, hull_triangles: HullTriangles
) -> np.ndarray:
    """The hull of `reduced` (its `planes`) grown to hold every one of `points`.

    Each face is pushed out to the farthest point along its normal. Every point
    lies in the cone from a point o of the hull through some face not through o,
    below that face pushed out; scaling the face about o by (own + push) / own,
    where own is o's depth below it, reaches that plane, so scaling each corner
    about o by the largest factor of its faces holds every point, without a
    second hull. With o on the planes whose faces need no push (a cut's caps:
    on the one cap, on the edge two caps share), those planes stay. Planes that
    share no corner (a cut can's two ends) are kept by the planes' own corners
    instead (`_pushed_planes`).
    """
    normals, offsets, triangles, areas = planes
    if not len(normals):
        return reduced
    centre = reduced.mean(axis=0)
    size = float(np.ptp(reduced, axis=0).max())
    own = offsets - normals @ centre
    # In float32, twice as fast; its rounding (a few 1e-7 of the points' reach) is added to every height, so
    # every point stays inside. Subtracted in float64 (as float64 points would be), a row at a time: (3, N) rows
    # are what the heights read.
    rows = np.empty((3, len(points)), np.float32)
    for k in range(3):
        np.subtract(points[:, k], centre[k], out=rows[k], dtype=np.float64, casting="same_kind")
    room = _farthest_along(normals.astype(np.float32), rows.T, own.astype(np.float32)).astype(np.float64)
    room += _HEIGHT_ROUNDING * max(float(rows.max()), -float(rows.min()))
    # A float32 cap is coplanar only within rounding: pushes below _PUSH_FLOOR of the size are that rounding.
    push = np.where(room - own > _PUSH_FLOOR * size, room - own, 0.0)
    if not push.any():
        return reduced
    found = _scaling_origin(push == 0.0, normals, own, areas, triangles, reduced, _PUSH_FLOOR * size)
    if found is None:
        return _pushed_planes(reduced_hull_points(points), points, hull_triangles)
    origin, held = found
    depth = np.where(held, 1.0, offsets - normals @ origin)
    scale = np.ones(len(reduced))
    if (depth > 1e-9 * size).all():
        factor = np.where(held, 1.0, 1.0 + push / depth)
        for k in range(3):
            np.maximum.at(scale, triangles[:, k], factor)
        moved = origin + (reduced - origin) * scale[:, None]
        # A pushed face nearly through o would move its corners far out: then the planes are pushed instead.
        if float(np.sqrt(((moved - reduced) ** 2).sum(axis=1).max())) <= _CORNER_REACH * float(push.max()):
            return moved
    return _pushed_planes(reduced_hull_points(points), points, hull_triangles)


def _scaling_origin(
    held: np.ndarray,
    normals: np.ndarray,
    own: np.ndarray,
    areas: np.ndarray,
    triangles: np.ndarray,
    reduced: np.ndarray,
    rounding: float,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Where `_pushed_out` scales about, and which faces stay: a point on every large plane of `held` faces (a
    cut's caps), so scaling keeps them, or the reduced points' mean if there is none; None if the planes have no
    corner in common (a cut can's two ends).

    A plane's faces are those with every corner on it within `rounding`: a float32 cap's thin triangles tilt
    by their corners' rounding and leave cap points above them, yet lie in the cap.
    """
    total = float(areas.sum())
    planes = []
    left = held.copy()
    corner_points, centre = reduced[triangles], reduced.mean(axis=0)
    while left.any():
        # The plane of the largest held face left. Small planes (a UV sphere's own triangles among the hull's)
        # may be crossed.
        first = int(np.argmax(np.where(left, areas, -1.0)))
        corners = corner_points @ normals[first] - (own[first] + normals[first] @ centre)
        plane = (np.abs(corners) <= rounding).all(axis=1)
        left &= ~plane
        left[first] = False
        if float(areas[plane].sum()) <= _HELD_AREA * total:
            break
        planes.append(plane)
    if not planes:
        return centre, held
    kept = functools.reduce(np.logical_or, planes)
    if len(planes) == 1:
        return (areas[kept] @ corner_points[kept].mean(axis=1)) / float(areas[kept].sum()), held | kept
    # Several planes (a piece cut twice): scaled about a point on the corners they share (an edge's, a vertex).
    shared = functools.reduce(np.intersect1d, [np.unique(triangles[plane]) for plane in planes])
    return (reduced[shared].mean(axis=0), held | kept) if len(shared) else None


def _pushed_planes(reduced: np.ndarray, points: np.ndarray, hull_triangles: HullTriangles) -> np.ndarray:
    """The corners of the hull of `reduced` with each face moved out to the farthest of `points`.

    The corners of an intersection of planes n . (x - c) <= r around an inner
    point c are the faces of the hull of the dual points n / r: a face
    u . q = d of that hull is the corner c + u / d.
    """
    normals, offsets, _triangles, _areas = _planes(reduced, hull_triangles(reduced))
    if not len(normals):
        return reduced
    # Of faces within _SAME_PLANE of one another only the first stays (each pushed out, the rest are not
    # needed to hold the points): pushed apart, nearly parallel faces meet far out.
    cosines = _product(normals, np.ascontiguousarray(normals.T))
    same = np.triu(cosines > np.cos(_SAME_PLANE), 1).any(axis=0)
    normals, offsets, cosines = normals[~same], offsets[~same], cosines[np.ix_(~same, ~same)]
    centre = reduced.mean(axis=0)
    size = float(np.ptp(reduced, axis=0).max())
    own = offsets - normals @ centre
    room = _farthest_along(normals, points - centre, own)
    push = np.where(room - own > _PUSH_FLOOR * size, room - own, 0.0)
    # Faces at a small angle pushed by different amounts meet far out (17 % of a sphere's radius): a face is
    # pushed at least as far as each other face, less the largest push per _SPREAD_ANGLE between their normals.
    # Only pushed faces within _SPREAD_ANGLE of a face can push it further.
    if push.max() > 0.0:
        face, other = np.nonzero((cosines > np.cos(_SPREAD_ANGLE)) & (push > 0.0)[None, :])
        spread = push[other] - push.max() * np.arccos(np.minimum(cosines[face, other], 1.0)) / _SPREAD_ANGLE
        push = push.copy()
        np.maximum.at(push, face, spread)
    room = own + push
    if not (room > 1e-9 * size).all():
        return reduced
    dual = np.unique(np.round(normals / room[:, None] * size, 9), axis=0) / size  # coplanar triangles: one plane
    corner_normals, corner_offsets, _triangles, _areas = _planes(dual, hull_triangles(dual))
    if not len(corner_normals) or not (corner_offsets > 0.0).all():
        return reduced
    corners = corner_normals / corner_offsets[:, None]
    # Should corners still end up far out, the inscribed hull is safer.
    reach = (
        (_product(normals, np.ascontiguousarray(corners.T)) - own[:, None]).max()
        if np.isfinite(corners).all()
        else np.inf
    )
    if reach > _CORNER_REACH * push.max() + 1e-9 * size:
        return reduced
    return np.unique(np.round(corners / size, 9), axis=0) * size + centre  # a corner of many faces: once


# A hull's triangles as planes: outward unit normals, offsets, the triangles themselves and their areas (`_planes`).
_HullPlanes = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _planes(points: np.ndarray, triangles: np.ndarray) -> _HullPlanes:
    """The hull triangles of `points` as planes n . x <= offset: outward unit normals, offsets, the triangles
    themselves and their areas, without those too thin to have a plane."""
    triangles = np.asarray(triangles, dtype=np.intp).reshape(-1, 3)
    a, b, c = (points[triangles[:, k]] for k in range(3))
    u, v = b - a, c - a
    normals = u[:, [1, 2, 0]] * v[:, [2, 0, 1]] - u[:, [2, 0, 1]] * v[:, [1, 2, 0]]  # np.cross costs 10x
    lengths = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    size = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    keep = lengths > 1e-12 * size * size
    normals = normals[keep] / lengths[keep, None]
    # The hull is convex: a face's normal points away from the mean of its points, whatever its winding.
    normals *= np.where(np.einsum("ij,ij->i", normals, a[keep] - points.mean(axis=0)) < 0.0, -1.0, 1.0)[:, None]
    return normals, np.einsum("ij,ij->i", normals, a[keep]), triangles[keep], lengths[keep] * 0.5


def _farthest_along(
    normals: np.ndarray, points: np.ndarray, floor: np.ndarray, cell_points: int = _CELL_POINTS
) -> np.ndarray:
    """The largest height of (N, 3) `points` along each of the unit `normals`, at least `floor`; exact.

    Many points are sorted into grid cells of about `cell_points` each. A cell
    whose bound along a normal (its box's support, or the slab around its
    principal plane) is not above the height reached so far cannot raise it, so
    each normal reads only the cells near its farthest point.
    """
    rows = np.ascontiguousarray(points.T)
    size = float(np.ptp(rows, axis=1).max()) if rows.shape[1] else 0.0
    if rows.shape[1] < _GROUPED_FROM * cell_points or size <= 0.0:
        return _heights_max(normals, rows, floor)
    cells = _Cells.of(rows, rows.shape[1] // cell_points, size)
    # Rounding in the bounds must never skip a cell that holds the farthest point: they are raised a little.
    bounds = np.ascontiguousarray(cells.bounds(normals).T) + 1e-9 * max(float(rows.max()), -float(rows.min()))
    farthest = floor.copy()
    for cell in np.argsort(-bounds.max(axis=1)).tolist():  # the highest bounds first: they raise the heights most
        faces = (bounds[cell] > farthest).nonzero()[0]
        if len(faces):
            # Not `_product`: a cell's rows are a view of the sorted rows, which einsum reads as fast as a copy.
            heights = np.einsum("ij,jk->ik", normals[faces], cells.points[cell]).max(axis=1)
            np.maximum(heights, farthest[faces], out=heights)
            farthest[faces] = heights
    return farthest


def _heights_max(normals: np.ndarray, rows: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """`_farthest_along` of (3, N) `rows`, every height read, in blocks of faces and points that stay in the
    cache (0.75-0.9x the time of one (F, N) product for a 2,600-vertex piece) and reuse one buffer."""
    farthest = floor.copy()
    points = max(1, min(rows.shape[1], _HEIGHT_BLOCK))
    faces = max(1, _HEIGHT_BLOCK // points)
    buffer = np.empty((faces, points), np.result_type(normals, rows))
    for start in range(0, rows.shape[1], points):
        part = np.ascontiguousarray(rows[:, start : start + points])
        for first in range(0, len(normals), faces):
            block = normals[first : first + faces]
            heights = buffer[: len(block), : part.shape[1]]
            np.einsum("ij,jk->ik", block, part, out=heights)
            reached = farthest[first : first + faces]
            np.maximum(reached, heights.max(axis=1), out=reached)
    return farthest


@dataclass(frozen=True)
class _Cells:
    """Points grouped by the grid cell they lie in, with what bounds each group's heights along a direction:
    its box (centre, half extents) and its principal plane (unit normal, thickness across it, reach along it)."""

    points: list[np.ndarray]  # (3, n) rows per cell: views of one sorted (3, N) array
    centre: np.ndarray  # (3, C)
    half: np.ndarray
    normal: np.ndarray
    thickness: np.ndarray  # (C,)
    reach: np.ndarray

    @classmethod
    def of(cls, rows: np.ndarray, count: int, size: float) -> _Cells:
        """About `count` occupied cells of (3, N) `rows`, which span `size`: a piece's vertices lie on a
        surface, so the grid is refined by the square root of the cells wanted over those a coarse one fills."""
        shifted = rows - rows.min(axis=1)[:, None]

        def keys(divisions: int, points: np.ndarray = shifted) -> np.ndarray:
            grid = np.minimum((points * (divisions / size)).astype(np.int32), divisions - 1)
            return (grid[0] * divisions + grid[1]) * divisions + grid[2]

        # How the points fill space, from a sample: every coarse cell a surface crosses holds dozens of them.
        sample = shifted[:, :: max(1, shifted.shape[1] // _COARSE_SAMPLE)]
        coarse = np.count_nonzero(np.bincount(keys(_COARSE_GRID, sample), minlength=_COARSE_GRID**3))
        divisions = int(np.clip(round(_COARSE_GRID * np.sqrt(count / coarse)), 1, _FINEST_GRID))
        key = keys(divisions)
        # Keys of 16 bits sort by radix (a stable sort): 0.3 against 3 ms for 65k points.
        order = np.argsort(key.astype(np.uint16) if divisions**3 <= 1 << 16 else key, kind="stable")
        counts = np.bincount(key, minlength=divisions**3)
        counts = counts[counts > 0]
        starts = np.cumsum(counts) - counts
        ordered = np.take(rows, order, axis=1)  # a third of the time of rows[:, order]
        lo = np.stack([np.minimum.reduceat(row, starts) for row in ordered])  # a row at a time: 2-3x faster
        hi = np.stack([np.maximum.reduceat(row, starts) for row in ordered])
        centre = (lo + hi) * 0.5
        offsets = ordered - np.repeat(centre, counts, axis=1)
        moments = np.empty((len(starts), 3, 3))
        for a in range(3):
            for b in range(a, 3):
                moments[:, a, b] = moments[:, b, a] = np.add.reduceat(offsets[a] * offsets[b], starts)
        normal = np.ascontiguousarray(np.linalg.eigh(moments)[1][:, :, 0].T)  # one LAPACK call for every cell
        # Row by row, summed in the order `sum(axis=0)` takes: the same values in less time.
        across = offsets[0] * np.repeat(normal[0], counts)
        across += offsets[1] * np.repeat(normal[1], counts)
        across += offsets[2] * np.repeat(normal[2], counts)
        along = np.einsum("ij,ij->j", offsets, offsets).astype(np.float64)
        along -= across * across
        np.maximum(along, 0.0, out=along)
        return cls(
            np.split(ordered, starts[1:], axis=1),
            centre,
            (hi - lo) * 0.5,
            normal,
            np.maximum.reduceat(np.abs(across), starts),
            np.sqrt(np.maximum.reduceat(along, starts)),
        )

    def bounds(self, normals: np.ndarray) -> np.ndarray:
        """(F, C): no point of a cell lies higher along a unit normal. Along n, a point r from the centre
        reaches n . r = (n . m)(m . r) + n' . r' <= |n . m| thickness + |n'| reach, with n' and r' across m."""
        cosines = _product(normals, self.normal)
        plane = np.abs(cosines) * self.thickness + np.sqrt(np.maximum(1.0 - cosines * cosines, 0.0)) * self.reach
        box = _product(np.abs(normals), self.half)
        return _product(normals, self.centre) + np.minimum(box, plane)


def spans_volume(points: np.ndarray) -> bool:
    """Whether `points` hold four that are not coplanar: what a convex hull collision shape needs.

    Measured along their principal axes: the thinnest spread must be more than a
    millionth of the widest.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 4 or not np.isfinite(points).all():
        return False
    centered = points - points.mean(axis=0)
    spread = np.sqrt(np.maximum(np.linalg.eigvalsh(centered.T @ centered), 0.0))  # np.cov costs 3x as long
    return bool(spread[0] > _FLAT * spread[2])


def solid_volume(
    mesh: MeshData, hull_volume: HullVolume, own_volume: float | None = None, closed: bool | None = None
) -> float:
    """The volume a body of `mesh` weighs: its own when it is closed (`own_volume`, if known), else its convex
    hull's. `closed` is `is_closed(mesh)`, when the caller knows it.

    An open mesh (a shell with holes, such as Suzanne) encloses no volume of its
    own; its hull is taken over TEST_DIRECTIONS support points, inscribed in the
    true hull (a sphere's is 9 % smaller), which is what the masses' shares need.
    """
    if is_closed(mesh) if closed is None else closed:
        return abs(volume_and_center(mesh)[0] if own_volume is None else own_volume)
    points = reduced_hull_points(mesh.positions, TEST_DIRECTIONS)
    return float(hull_volume(points)) if spans_volume(points) else 0.0


def concavity(mesh: MeshData, hull_volume: HullVolume, volume: float | None = None) -> float:
    """How far a closed mesh is from convex: (volume of its test hull - its volume) / its volume; 0 for a sheet.

    `volume` is the mesh's own, when the caller knows it (a cut does). The test
    hull is inscribed in the true one (TEST_DIRECTIONS support points), so a
    round convex mesh measures slightly below 0.
    """
    test_points = reduced_hull_points(mesh.positions, TEST_DIRECTIONS)
    return _concavity(_own_volume(mesh, volume), _test_volume(test_points, hull_volume))


def enclosing_hull_if_convex(
    mesh: MeshData, hull_triangles: HullTriangles, volume: float | None = None
) -> np.ndarray | None:
    """`enclosing_hull_points` of a closed mesh's vertices if it is convex, else None.

    Convex as `concavity` measures it, but against the hull the enclosing hull
    grows from (ENCLOSING_DIRECTIONS support points), not a test hull of its
    own: one hull for both. That hull is finer, so a round piece measures
    closer to 0 (docs/collision.md). `volume` is the mesh's own, when the
    caller knows it.
    """
    points = _as_points(mesh.positions)
    reduced = reduced_hull_points(points, ENCLOSING_DIRECTIONS)
    planes = _planes(reduced, hull_triangles(reduced))
    if _concavity(_own_volume(mesh, volume), _volume_within(planes, reduced.mean(axis=0))) > CONCAVITY:
        return None
    return _pushed_out(reduced, planes, points, hull_triangles)


def hull_mesh(points: np.ndarray, hull_triangles: HullTriangles) -> MeshData | None:
    """The convex hull of (N, 3) `points` as a closed triangle mesh of them (points inside it stay, loose); None
    when they are flat or fewer than four."""
    points = _as_points(points)
    triangles = np.asarray(hull_triangles(points), dtype=np.intp).reshape(-1, 3)
    if not len(triangles):
        return None
    return MeshData(points, triangles.reshape(-1), np.arange(0, triangles.size + 1, 3))


def hull_halves(hull: MeshData, plane_point: np.ndarray, plane_normal: np.ndarray) -> tuple[MeshData, MeshData] | None:
    """A closed convex hull (`hull_mesh`, or a half of one) cut by a plane: its (upper, lower) halves, each the
    hull of what the hull held on its side; None when the plane misses it.

    A convex piece's halves lie in its hull's halves. Cutting a hull of a few hundred faces costs a fraction of
    the enclosing hull of each half, which reads every vertex (docs/collision.md, "Hulls handed down")."""
    cut = slice_mesh(hull, plane_point, plane_normal, checked=True)  # a stored hull's caps are flat in float32 only
    return None if cut.missed else (cut.upper, cut.lower)


def inherited_hull_fits(hull: MeshData, mesh: MeshData, volume: float | None = None) -> bool:
    """Whether `hull`, a closed mesh's share of its source's hull (`hull_halves`, in the mesh's space), can be its
    enclosing hull: it spans the mesh's bounding box and holds at most INHERITED_FIT more than the mesh's volume
    (`volume`, when the caller knows it).

    Every vertex of a source's half lies in the source's hull's half, so only a hull that no longer matches its
    piece (its helper or mesh edited since) fails the first test; a piece much thinner than its source's hull
    is loose about it fails the second, and gets a hull of its own."""
    own = _own_volume(mesh, volume)
    held = abs(volume_and_center(hull)[0])
    if not own > 0.0 or not own * (1.0 - _HELD_VOLUME) <= held <= own * (1.0 + INHERITED_FIT):
        return False
    low, high = column_ranges(mesh.positions)
    hull_low, hull_high = column_ranges(hull.positions)
    floor = _PUSH_FLOOR * float((high - low).max())
    return bool((hull_low <= low + floor).all() and (hull_high >= high - floor).all())


def _volume_within(planes: _HullPlanes, inside: np.ndarray) -> float:
    """The volume a closed hull's `planes` bound: the cones from a point `inside` to its triangles."""
    normals, offsets, _triangles, areas = planes
    return float(areas @ (offsets - normals @ inside)) / 3.0 if len(areas) else 0.0


def convex_parts(
    mesh: MeshData,
    hull_volume: HullVolume,
    *,
    max_concavity: float = CONCAVITY,
    max_parts: int = MAX_PARTS,
    directions: int = HULL_DIRECTIONS,
    hull_triangles: HullTriangles | None = None,
    volume: float | None = None,
) -> list[np.ndarray]:
    """An approximate convex decomposition of a closed mesh: one reduced hull point set per part.

    A convex mesh (concavity at most `max_concavity`) is one part. Otherwise the
    part whose hull has the most volume to spare is cut, again and again, by the
    plane across one of its axes or principal axes (at its vertices' coordinates
    or at sixths of its extent) that leaves the least hull volume on the two sides, until every part is within
    `max_concavity` or there are `max_parts`. Cuts are capped with `slice_mesh`, so
    each part stays closed and keeps a true volume. A mesh without volume (a sheet)
    is one part. `hull_volume` measures the parts' test hulls. With `hull_triangles`,
    each part's hull holds all of its points (`enclosing_hull_points`). `volume`
    is the mesh's own, when the caller knows it.
    """
    if max_parts < 1:
        raise ValueError(f"max_parts must be at least 1, got {max_parts}")
    if not (np.isfinite(max_concavity) and max_concavity >= 0.0):
        raise ValueError(f"max_concavity must be a non-negative number, got {max_concavity!r}")
    parts = [_Part.of(mesh, directions, hull_volume, volume)]
    while len(parts) < max_parts:
        worst = max(range(len(parts)), key=lambda i: parts[i].spare)
        if parts[worst].concavity <= max_concavity:
            break
        halves = _split(parts[worst].mesh, directions, hull_volume)
        if halves is None:
            break
        parts[worst : worst + 1] = halves
    if hull_triangles is not None:
        return [enclosing_hull_points(part.mesh.positions, hull_triangles) for part in parts]
    return [part.hull_points for part in parts]


# -- decomposition -----------------------------------------------------------


@dataclass
class _Part:
    mesh: MeshData
    hull_points: np.ndarray
    volume: float
    test_hull_volume: float

    @classmethod
    def of(cls, mesh: MeshData, directions: int, hull_volume: HullVolume, volume: float | None = None) -> _Part:
        test_points, points = _support_points(mesh.positions, (TEST_DIRECTIONS, directions))
        return cls(mesh, points, _own_volume(mesh, volume), _test_volume(test_points, hull_volume))

    @property
    def spare(self) -> float:
        return self.test_hull_volume - self.volume

    @property
    def concavity(self) -> float:
        return _concavity(self.volume, self.test_hull_volume)


def _concavity(volume: float, test_hull_volume: float) -> float:
    return (test_hull_volume - volume) / volume if volume > 0.0 else 0.0


def _own_volume(mesh: MeshData, known: float | None) -> float:
    return abs(volume_and_center(mesh)[0] if known is None else known)


def _test_volume(test_points: np.ndarray, hull_volume: HullVolume) -> float:
    return float(hull_volume(test_points)) if spans_volume(test_points) else 0.0


def _split(mesh: MeshData, directions: int, hull_volume: HullVolume) -> list[_Part] | None:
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
    score_directions = _score_directions()
    sample_support, edge_support = samples @ score_directions.T, edge_points @ score_directions.T
    for normal in _split_normals(axes):
        offsets = _split_offsets(frame @ normal)
        if not len(offsets):
            continue
        scores = _split_scores(sample_support, edge_support, samples @ normal, edge_points @ normal, offsets, eps)
        k = int(np.argmin(scores))
        if best is None or scores[k] < best[0]:
            best = (float(scores[k]), normal, float(offsets[k]))
    if best is None:
        return None
    _score, normal, offset = best
    world_normal = axes @ normal
    result = slice_mesh(mesh, world_normal * offset, world_normal)
    if result.missed:
        return None
    halves = [_Part.of(half, directions, hull_volume) for half in (result.upper, result.lower)]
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


def _split_scores(
    sample_support: np.ndarray,
    edge_support: np.ndarray,
    heights: np.ndarray,
    edge_heights: np.ndarray,
    offsets: np.ndarray,
    eps: float,
) -> np.ndarray:
    """Hull volume left on the two sides of each cut at `offsets` along one normal, estimated from sample
    vertices and where sampled edges cross, all cuts at once.

    `sample_support` (S, D) and `edge_support` (E, 2, D) are the samples' and
    the edges' ends' heights along the score directions; `heights` and
    `edge_heights` along the normal. Each side's polytope is bounded by the
    support planes of the score directions (the axes among them give its box)
    and counted on a grid. Vertices on the plane (within `eps`) belong to a side
    only through an edge into it, as in the cut itself: the far tip of a
    channel's arm lying on the plane must not stretch the other side's hull
    across the channel.
    """
    directions = _score_directions()
    count = len(directions)
    # Samples above an offset are a suffix of them in height order, those below a prefix: their supports are
    # running maxima over the blocks between the offsets.
    order = np.argsort(heights)
    ranked = heights[order]
    first_above = np.searchsorted(ranked, offsets + eps, side="right")
    end_below = np.searchsorted(ranked, offsets - eps, side="left")
    bounds = np.unique(np.concatenate([[0], first_above, end_below]))
    bounds = bounds[bounds < len(ranked)]
    blocks = np.maximum.reduceat(sample_support[order], bounds, axis=0)
    suffix = np.maximum.accumulate(blocks[::-1], axis=0)[::-1]
    prefix = np.maximum.accumulate(blocks, axis=0)
    size = len(ranked)
    above = np.where(
        (first_above < size)[:, None], suffix[np.searchsorted(bounds, np.minimum(first_above, size - 1))], -np.inf
    )
    below = np.where((end_below > 0)[:, None], prefix[np.searchsorted(bounds, np.maximum(end_below, 1)) - 1], -np.inf)
    # Where sampled edges cross each plane: the same point for both sides, which differ only in the edges with
    # an end on the plane. One row per (offset, edge) pair that crosses, grouped by offset.
    ends = edge_heights[None] - offsets[:, None, None]  # (K, E, 2)
    up, down = ends > eps, ends < -eps
    into_above, into_below = up[..., 0] != up[..., 1], down[..., 0] != down[..., 1]
    plane, edge = np.nonzero(into_above | into_below)
    ha, hb = ends[plane, edge, 0], ends[plane, edge, 1]
    start = edge_support[edge, 0]
    crossing = start + (ha / (ha - hb))[:, None] * (edge_support[edge, 1] - start)
    groups = np.searchsorted(plane, np.arange(len(offsets)))
    has_pairs = np.bincount(plane, minlength=len(offsets)) > 0  # reduceat gives an empty group its next row
    sides = []
    for into in (into_above, into_below):
        crosses = into[plane, edge]
        rows = np.concatenate([np.where(crosses[:, None], crossing, -np.inf), np.full((1, count), -np.inf)])
        maxima = np.maximum.reduceat(rows, groups, axis=0)  # the closing row keeps every group's start in range
        sides.append(
            (np.where(has_pairs[:, None], maxima, -np.inf), np.bincount(plane[crosses], minlength=len(offsets)))
        )
    crossing_support = np.concatenate([sides[0][0], sides[1][0]])
    points = np.concatenate([size - first_above + sides[0][1], end_below + sides[1][1]])
    support = np.where(points[:, None] > 0, np.maximum(np.concatenate([above, below]), crossing_support), 0.0)
    hi, lo = support[:, count - 6 : count - 3], -support[:, count - 3 :]
    extent = np.maximum(hi - lo, 0.0)
    # Each side's box grid along the directions, as lo's heights plus the unit grid's scaled by the box.
    scaled = (extent[:, :, None] * directions.T[None]).astype(np.float32)
    room = (support - lo @ directions.T).astype(np.float32)
    grid = np.matmul(_unit_grid()[None], scaled)  # einsum takes 5x as long
    inside = (grid <= room[:, None, :]).all(axis=2).mean(axis=1)
    volumes = np.where(points >= 4, inside * np.prod(extent, axis=1), 0.0)
    return volumes[: len(offsets)] + volumes[len(offsets) :]


@lru_cache(maxsize=1)
def _score_directions() -> np.ndarray:
    return np.concatenate([fibonacci_directions(_SCORE_DIRECTIONS), np.eye(3), -np.eye(3)])


@lru_cache(maxsize=1)
def _unit_grid() -> np.ndarray:
    ticks = (np.arange(_SCORE_GRID) + 0.5) / _SCORE_GRID
    return np.stack(np.meshgrid(ticks, ticks, ticks, indexing="ij"), axis=-1).reshape(-1, 3).astype(np.float32)


# -- reduction ---------------------------------------------------------------


def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`a @ b` without BLAS, for products along a mesh's vertices: BLAS's threads cost several times the
    arithmetic when the cores are busy (1.4 ms against 0.43 ms for (256, 3) x (3, 900) at a load of 9 on 2
    cores), though BLAS stays faster for the scoring's short products. A transposed view as `b` takes einsum's
    slow path (4x), so it is copied first."""
    return np.einsum("ij,jk->ik", a, np.ascontiguousarray(b))


def _whitened(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points as (3, N) rows in their principal axes, each axis scaled to [-1, 1] (flat axes left unscaled),
    and the indices of the lowest and highest point along each of the points' own axes.

    Rows, not (N, 3) columns: numpy reduces contiguous rows several times faster.
    """
    rows = np.array(points.T, dtype=np.float64, order="C")
    extremes = np.concatenate([rows.argmin(axis=1), rows.argmax(axis=1)])
    rows -= rows.mean(axis=1)[:, None]
    # Not `_product`: along the long axis einsum takes its slow path (1.8 against 0.2 ms for 65k points).
    _values, axes = np.linalg.eigh(np.einsum("ik,jk->ij", rows, rows))
    frame = _product(axes.T, rows)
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
