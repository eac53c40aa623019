"""`core.mesh.convex`: reduced hull points, the convex decomposition and body volumes, without Blender.

The reference quickhull (`tests/support/quickhull.py`) is checked against its definition (every point below every face,
every vertex an input point) and against exact volumes; the reduced hull
against the full one; the decomposition by what a collider needs: a convex
mesh stays one part, a channel's parts leave its gap open, and the parts'
hulls together cover the mesh.
"""

from __future__ import annotations

import functools
import pathlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blade_slice.core import slice_mesh
from blade_slice.core.mesh import convex
from blade_slice.core.mesh.mass import volume_and_center
from blade_slice.core.mesh.mesh_data import MeshData
from tests.support import primitives, quickhull

DATA = pathlib.Path(__file__).parent / "data"
HULL_TOLERANCE = 1e-9
ROUND_TOLERANCE = 0.015  # of the mesh's size: how far a curved mesh's vertices may be outside its reduced hulls


def moved(mesh: MeshData, rotation: np.ndarray, offset) -> MeshData:
    return MeshData(mesh.positions @ rotation.T + np.asarray(offset), mesh.corner_verts, mesh.face_offsets)


def random_rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def box_surface_points(dims, per_edge: int = 9) -> np.ndarray:
    """Points on a box's faces, many of them coplanar, centred at the origin."""
    t = np.linspace(-0.5, 0.5, per_edge)
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1).reshape(-1, 3)
    on_face = (np.abs(grid) == 0.5).any(axis=1)
    return grid[on_face] * np.asarray(dims, dtype=np.float64)


def inside_any(parts: list[np.ndarray], points: np.ndarray, tolerance: float) -> np.ndarray:
    hulls = [quickhull.convex_hull(p) for p in parts]
    return np.min([h.signed_distances(points) for h in hulls], axis=0) <= tolerance


# -- quickhull ---------------------------------------------------------------


@pytest.mark.parametrize("count, seed", [(5, 0), (30, 1), (300, 2)])
def test_hull_holds_every_point_and_is_made_of_them(count, seed):
    points = np.random.default_rng(seed).normal(size=(count, 3))
    hull = quickhull.convex_hull(points)
    assert len(hull.triangles) >= 4
    assert np.abs(hull.signed_distances(points)).min() < HULL_TOLERANCE  # faces pass through points
    assert hull.signed_distances(points).max() <= HULL_TOLERANCE
    # Each vertex is one of the input points.
    gaps = np.linalg.norm(hull.vertices[:, None] - points[None], axis=2).min(axis=1)
    assert gaps.max() == 0.0
    # A closed surface: every directed edge appears once and its reverse once.
    t = hull.triangles
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    keys = set(map(tuple, edges.tolist()))
    assert len(keys) == len(edges)
    assert all((b, a) in keys for a, b in keys)
    # Euler: V - E + F = 2 for a triangulated sphere.
    assert len(hull.vertices) - len(edges) // 2 + len(t) == 2


def test_hull_volume_of_a_box_with_coplanar_points_is_exact():
    points = box_surface_points((2.0, 3.0, 0.5))
    hull = quickhull.convex_hull(points)
    assert hull.volume == pytest.approx(3.0, rel=1e-12)
    assert len(hull.vertices) == 8  # coplanar face points add no vertices


def test_hull_volume_of_a_tetrahedron_and_moved_copies():
    tetra = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]], float)
    inner = np.random.default_rng(3).dirichlet(np.ones(4), size=50) @ tetra
    points = np.concatenate([tetra, inner])
    assert quickhull.hull_volume(points) == pytest.approx(1.0, rel=1e-12)
    rotation = random_rotation(4)
    assert quickhull.hull_volume(points @ rotation.T + [1e3, -2e3, 5e2]) == pytest.approx(1.0, rel=1e-9)


def closed_surface(hull: quickhull.ConvexHull) -> bool:
    """Every directed edge once and its reverse once, and V - E + F = 2."""
    t = hull.triangles
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    keys = set(map(tuple, edges.tolist()))
    paired = len(keys) == len(edges) and all((b, a) in keys for a, b in keys)
    return paired and len(hull.vertices) - len(edges) // 2 + len(t) == 2


def cut_sphere_halves(normal, segments: int = 64, rings: int = 21) -> list[MeshData]:
    """Both halves of a UV sphere of radius 0.5 cut through its centre, in float32 as Blender holds them."""
    result = slice_mesh(primitives.uv_sphere(segments, rings, radius=0.5), (0.0, 0.0, 0.0), normal)
    return [
        MeshData(half.positions.astype(np.float32), half.corner_verts, half.face_offsets)
        for half in (result.upper, result.lower)
    ]


def tilted(normal, degrees: float) -> np.ndarray:
    """`normal` normalised and rotated by `degrees` about x."""
    a = np.radians(degrees)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])
    return rotation @ (np.asarray(normal, dtype=np.float64) / np.linalg.norm(normal))


@pytest.mark.parametrize("name", ["cut_sphere_half_0", "cut_sphere_half_1"])
def test_hull_of_a_cut_sphere_half_with_its_coplanar_cap(name):
    # Two halves of a 64 x 21 UV sphere of radius 0.5 cut through its centre, recentred, float32 (64 points on
    # the cap). The old quickhull took the cap faces the eye touched only at a corner: 65k triangles, volume 328.
    points = np.load(DATA / f"{name}.npy")
    hull = quickhull.convex_hull(points)
    assert closed_surface(hull)
    assert hull.signed_distances(points).max() <= hull.tolerance <= 1e-5
    # Between the hull of some of its points and the half ball it is inscribed in (the piece's own volume is
    # 0.25992 and the piece is convex).
    reduced = convex.reduced_hull_points(points, convex.TEST_DIRECTIONS)
    assert quickhull.hull_volume(reduced) <= hull.volume <= np.pi / 12
    assert hull.volume == pytest.approx(0.259919, abs=1e-5)
    assert quickhull.hull_volume(reduced) > 0.9 * hull.volume


@pytest.mark.parametrize("degrees", [0.0, 12.0, 45.0, 90.0, 150.0])
def test_cut_sphere_halves_from_the_slicer_are_one_part(degrees):
    # The halves of the lead's report were split into 3 and 2 parts, at 0.3-1.2 s each.
    for half in cut_sphere_halves(tilted((0.8, 0.1, 0.3), degrees)):
        volume, center = volume_and_center(half)
        half = moved(half, np.eye(3), -center)
        assert -0.15 < convex.concavity(half, quickhull.hull_volume) < 0.0  # the test hull is inscribed, and close
        parts = convex.convex_parts(half, quickhull.hull_volume)
        assert len(parts) == 1
        assert 0.97 * volume < quickhull.hull_volume(parts[0]) <= volume * (1 + 1e-6)


@st.composite
def hull_inputs(draw) -> tuple[np.ndarray, float | None]:
    """Points of one kind, each hard for a hull in its own way, and their hull's volume when it is known."""
    kind = draw(st.sampled_from(["cloud", "sphere", "cut sphere", "box"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    volume = None
    if kind == "cloud":
        points = rng.normal(size=(draw(st.integers(4, 300)), 3))
    elif kind == "sphere":  # every point a vertex
        points = rng.normal(size=(draw(st.integers(4, 300)), 3))
        points /= np.linalg.norm(points, axis=1)[:, None]
    elif kind == "cut sphere":  # float32, the cap's points coplanar only within its rounding
        half = cut_sphere_halves(rng.normal(size=3), draw(st.integers(8, 48)), draw(st.integers(4, 24)))[0]
        points, volume = half.positions, volume_and_center(half)[0]
    else:  # many points on each face, in float32 or exact
        dims = rng.uniform(0.05, 3.0, 3)
        points = box_surface_points(dims, draw(st.integers(2, 9))) @ random_rotation(int(rng.integers(1000))).T
        volume = float(np.prod(dims))
        if draw(st.booleans()):
            points = points.astype(np.float32)
    scale = 10.0 ** draw(st.integers(-3, 3))
    offset = draw(st.sampled_from([0.0, 1.0, 1e3])) * scale
    points = np.asarray(points, dtype=np.float64) * scale + offset
    return points, None if volume is None else volume * scale**3


@settings(max_examples=40)
@given(hull_inputs())
def test_hull_holds_every_point_within_its_tolerance(drawn):
    points, volume = drawn
    hull = quickhull.convex_hull(points)
    size = float(np.ptp(points, axis=0).max())
    assert closed_surface(hull)
    assert hull.signed_distances(points).max() <= hull.tolerance <= 1e-4 * size
    assert 0.0 < hull.volume <= np.prod(np.ptp(points, axis=0)) * (1 + 1e-9)
    if volume is not None:  # convex pieces and boxes: their hull is themselves
        assert hull.volume == pytest.approx(volume, rel=1e-4)


@pytest.mark.parametrize(
    "points",
    [
        np.zeros((0, 3)),
        np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]),
        np.random.default_rng(5).normal(size=(40, 3)) * [1.0, 1.0, 0.0],  # flat
        np.outer(np.linspace(0, 1, 10), [1.0, 2.0, 3.0]),  # collinear
    ],
)
def test_degenerate_point_sets_have_no_volume(points):
    hull = quickhull.convex_hull(points)
    assert len(hull.triangles) == 0
    assert hull.volume == 0.0


# -- reduced hull ------------------------------------------------------------


def test_fibonacci_directions_are_unit_and_spread():
    d = convex.fibonacci_directions(256)
    assert d.shape == (256, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=0.01)
    with pytest.raises(ValueError, match="at least 4"):
        convex.fibonacci_directions(3)


@pytest.mark.parametrize("segments, rings", [(64, 32), (256, 128), (724, 362)])
def test_reduced_hull_of_a_sphere_is_a_few_hundred_points_within_three_percent(segments, rings):
    sphere = primitives.uv_sphere(segments, rings)  # convex: its full hull is itself
    points = convex.reduced_hull_points(sphere.positions)
    assert 200 <= len(points) <= convex.MAX_HULL_POINTS
    assert len(np.unique(points, axis=0)) == len(points)
    # Every reduced point is a vertex of the sphere, so the reduced hull is inscribed.
    assert np.isin(points.view([("", points.dtype)] * 3), sphere.positions.view([("", points.dtype)] * 3)).all()
    # The extremes along the mesh's own axes are kept: a piece lying as it stood rests on its true bottom.
    np.testing.assert_array_equal(points.min(axis=0), sphere.positions.min(axis=0))
    np.testing.assert_array_equal(points.max(axis=0), sphere.positions.max(axis=0))
    volume = volume_and_center(sphere)[0]
    error = (volume - quickhull.hull_volume(points)) / volume
    assert 0.0 <= error < 0.03


def test_reduced_hull_of_a_tilted_plank_keeps_all_eight_corners():
    # Whitening makes a thin tilted plank as easy as a cube: no corner is lost.
    points = box_surface_points((4.0, 0.2, 0.05), per_edge=41) @ random_rotation(6).T + [3.0, 1.0, -2.0]
    reduced = convex.reduced_hull_points(points)
    assert quickhull.hull_volume(reduced) == pytest.approx(4.0 * 0.2 * 0.05, rel=1e-9)


def test_reduced_hull_of_a_half_sphere_piece_from_the_slicer():
    from blade_slice.core import slice_mesh

    sphere = primitives.uv_sphere(362, 181, triangulate=True)  # about 130k triangles
    piece = slice_mesh(sphere, (0.1, 0.0, 0.0), (0.3, 0.2, 1.0)).upper
    points = convex.reduced_hull_points(piece.positions)
    volume = volume_and_center(piece)[0]
    assert len(points) <= convex.MAX_HULL_POINTS
    assert 0.0 <= (volume - quickhull.hull_volume(points)) / volume < 0.03


@pytest.mark.parametrize("half", [False, True], ids=["sphere", "half sphere"])
def test_enclosing_hull_holds_every_point_and_keeps_the_cap(half):
    sphere = primitives.uv_sphere(64, 32)
    normal = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    mesh = slice_mesh(sphere, (0.1, 0.0, 0.0), normal).upper if half else sphere
    points = mesh.positions.astype(np.float64)
    corners = convex.enclosing_hull_points(points, quickhull.hull_triangles)
    hull = quickhull.convex_hull(corners)
    inscribed = quickhull.convex_hull(convex.reduced_hull_points(points))
    assert inscribed.signed_distances(points).max() > 0.02  # the reduced hull's sagitta, radius 1
    assert hull.signed_distances(points).max() <= 1e-6
    volume = volume_and_center(mesh)[0]
    assert 1.0 < hull.volume / volume < 1.02  # outside by less than the sagitta
    assert len(corners) <= 4 * convex.MAX_HULL_POINTS
    if half:  # the cap stays a face: two halves still meet there
        assert ((corners - (0.1, 0.0, 0.0)) @ normal).min() > -1e-6


@functools.cache
def real_halves() -> dict[str, MeshData]:
    """Upper halves of the reference models, a torus and a sphere of 4,259 vertices (read by cells by default)."""
    from tests.support.reference_models import REFERENCE_MODELS, reference_model

    halves = {}
    for name in REFERENCE_MODELS:
        model = reference_model(name)
        halves[name] = slice_mesh(model, model.positions.mean(axis=0), (0.3, 1.0, 0.2)).upper
    halves["torus"] = slice_mesh(primitives.torus(), (0.0, 0.0, 0.0), (0.2, 0.1, 1.0)).upper
    halves["sphere"] = slice_mesh(primitives.uv_sphere(128, 64), (0.0, 0.0, 0.0), (0.8, 0.1, 0.3)).upper
    return halves


@pytest.mark.parametrize("name", ["cow", "spot", "fandisk", "torus", "sphere"])
@pytest.mark.parametrize("cell_points", [8, None], ids=["small cells", "default cells"])
def test_farthest_heights_read_by_cells_are_those_of_every_point(name, cell_points):
    points = real_halves()[name].positions.astype(np.float64)
    reduced = convex.reduced_hull_points(points)
    normals, offsets = quickhull.hull_planes(reduced)
    centre = reduced.mean(axis=0)
    floor = offsets - normals @ centre
    every = np.maximum(floor, ((points - centre) @ normals.T).max(axis=0))
    size = float(np.ptp(points, axis=0).max())
    for order in (np.arange(len(points)), np.random.default_rng(4).permutation(len(points))):
        kwargs = {} if cell_points is None else {"cell_points": cell_points}
        farthest = convex._farthest_along(normals, points[order] - centre, floor, **kwargs)
        np.testing.assert_allclose(farthest, every, rtol=0.0, atol=1e-12 * size)
    assert (every > floor + 1e-6 * size).any()  # the pushes are not all zero: the test can fail


@pytest.mark.parametrize("seed", range(4))
def test_farthest_heights_of_a_cloud_read_by_cells_are_those_of_every_point(seed):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(6000, 3)) * (3.0, 1.0, 0.01 if seed == 3 else 0.5) + rng.normal(size=3) * 100.0
    normals = rng.normal(size=(50, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    floor = np.where(rng.random(50) < 0.5, -np.inf, (points[:10] @ normals.T).max(axis=0))
    every = np.maximum(floor, (points @ normals.T).max(axis=0))
    farthest = convex._farthest_along(normals, points, floor, cell_points=64)
    np.testing.assert_allclose(farthest, every, rtol=0.0, atol=1e-9)


def test_farthest_heights_of_a_big_float32_half_are_those_of_every_point():
    """A half as a cut writes it (float32), big enough that how the grid fills is measured from a sample."""
    half = slice_mesh(primitives.uv_sphere(400, 200), (0.05, 0.0, 0.0), (0.3, 0.2, 1.0)).upper
    positions = half.positions.astype(np.float32)
    assert len(positions) > 2 * convex._COARSE_SAMPLE  # the sample is taken: the test can fail
    reduced = convex.reduced_hull_points(positions)
    normals, offsets = quickhull.hull_planes(reduced)
    centre = reduced.mean(axis=0)
    rows = (positions - centre).astype(np.float32)
    normals, floor = normals.astype(np.float32), (offsets - normals @ centre).astype(np.float32)
    every = np.maximum(floor, np.einsum("ij,jk->ik", normals, np.ascontiguousarray(rows.T)).max(axis=1))
    np.testing.assert_array_equal(convex._farthest_along(normals, rows, floor), every)
    assert (every > floor).any()


def test_a_hull_of_float32_positions_is_the_hull_of_their_values_in_float64():
    """float32 positions are read as they are, without a float64 copy: the corners do not change."""
    positions = real_halves()["sphere"].positions.astype(np.float32)
    corners = convex.enclosing_hull_points(positions, quickhull.hull_triangles)
    assert corners.dtype == np.float64
    np.testing.assert_array_equal(
        corners, convex.enclosing_hull_points(positions.astype(np.float64), quickhull.hull_triangles)
    )


@pytest.mark.parametrize("name", ["cow", "spot", "fandisk", "torus", "sphere"])
def test_enclosing_hull_of_real_halves_holds_every_vertex(name):
    points = real_halves()[name].positions.astype(np.float64)
    hull = quickhull.convex_hull(convex.enclosing_hull_points(points, quickhull.hull_triangles))
    assert hull.signed_distances(points).max() <= 1e-6 * float(np.ptp(points, axis=0).max())


@pytest.mark.parametrize("name", ["sphere", "torus"])
def test_the_hull_of_a_convex_mesh_comes_with_its_test(name):
    # The test measures the mesh against the hull its enclosing hull grows from: one hull for both.
    mesh = real_halves()[name]
    volume = volume_and_center(mesh)[0]
    reduced = convex.reduced_hull_points(mesh.positions, convex.ENCLOSING_DIRECTIONS)
    measured = (quickhull.hull_volume(reduced) - volume) / volume
    for known in (None, volume):
        hull = convex.enclosing_hull_if_convex(mesh, quickhull.hull_triangles, known)
        if measured > convex.CONCAVITY:
            assert hull is None
        else:
            expected = convex.enclosing_hull_points(mesh.positions, quickhull.hull_triangles)
            np.testing.assert_array_equal(hull, expected)
    assert (measured > convex.CONCAVITY) == (name == "torus")
    # The coarser test hull of `concavity` (small pieces) decides alike, a little lower.
    coarse = convex.concavity(mesh, quickhull.hull_volume)
    assert (coarse > convex.CONCAVITY) == (name == "torus") and coarse < measured


@pytest.mark.parametrize("name", ["cow", "spot", "fandisk", "torus", "sphere"])
def test_the_volume_of_a_hull_from_its_planes_is_the_hull_volume(name):
    reduced = convex.reduced_hull_points(real_halves()[name].positions, convex.ENCLOSING_DIRECTIONS)
    planes = convex._planes(reduced, quickhull.hull_triangles(reduced))
    for inside in (reduced.mean(axis=0), reduced[0]):  # any point of the hull, on it too
        assert convex._volume_within(planes, inside) == pytest.approx(quickhull.hull_volume(reduced), rel=1e-9)


def test_enclosing_hull_of_a_tilted_box_is_the_box():
    rotation = random_rotation(3)
    points = box_surface_points((1.0, 0.4, 0.2), per_edge=9) @ rotation.T + [2.0, -1.0, 0.5]
    corners = convex.enclosing_hull_points(points, quickhull.hull_triangles)
    assert len(corners) == 8
    assert quickhull.hull_volume(corners) == pytest.approx(1.0 * 0.4 * 0.2, rel=1e-9)


def test_convex_parts_pushed_out_of_a_channel_are_still_its_three_boxes():
    parts = convex.convex_parts(channel(), quickhull.hull_volume, hull_triangles=quickhull.hull_triangles)
    assert len(parts) == 3
    assert sum(quickhull.hull_volume(part) for part in parts) == pytest.approx(volume_and_center(channel())[0])


# -- decomposition -----------------------------------------------------------


def channel() -> MeshData:
    """A C-shaped prism: back wall at x < -0.5, arms above y > 0.5 and below y < -0.5, gap open to +X."""
    return primitives.c_prism(width=2.0, height=2.0, depth=1.0, thickness=0.5, gap=1.0)


def gap_points() -> np.ndarray:
    """A grid filling the channel's gap, kept 5% of the gap's width away from its walls."""
    x = np.linspace(-0.45, 0.95, 8)
    y = np.linspace(-0.45, 0.45, 6)
    z = np.linspace(-0.45, 0.45, 6)
    return np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1).reshape(-1, 3)


@pytest.mark.parametrize("seed", [None, 7])
def test_channel_splits_into_parts_that_leave_its_gap_open(seed):
    mesh = channel()
    points = gap_points()
    if seed is not None:  # tilted and moved: the cuts must follow the principal axes
        rotation = random_rotation(seed)
        mesh, points = moved(mesh, rotation, [2.0, 0.0, 1.0]), points @ rotation.T + [2.0, 0.0, 1.0]
    parts = convex.convex_parts(mesh, quickhull.hull_volume)
    assert 3 <= len(parts) <= convex.MAX_PARTS
    size = np.ptp(mesh.positions, axis=0).max()
    assert not inside_any(parts, points, 0.0).any()
    assert inside_any(parts, mesh.positions, 1e-9 * size).all()
    volume = volume_and_center(mesh)[0]
    hulls = sum(quickhull.hull_volume(p) for p in parts)
    assert volume * (1 - 1e-9) <= hulls <= volume * (1 + convex.CONCAVITY)


def test_float32_u_channel_splits_into_at_least_three_parts():
    # The C prism turned to open upwards, in float32 as a piece from Blender.
    turn = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # +X (the gap) to +Z
    mesh = single(moved(channel(), turn, [0.0, 0.0, 0.0]))
    parts = convex.convex_parts(mesh, quickhull.hull_volume)
    assert 3 <= len(parts) <= convex.MAX_PARTS
    assert not inside_any(parts, gap_points() @ turn.T, 0.0).any()


def test_axis_aligned_channel_is_three_exact_boxes():
    parts = convex.convex_parts(channel(), quickhull.hull_volume)
    assert len(parts) == 3
    assert sum(quickhull.hull_volume(p) for p in parts) == pytest.approx(2.5, rel=1e-12)


def single(mesh: MeshData) -> MeshData:
    """The mesh in float32, as Blender holds it: its coplanar faces are coplanar only within rounding."""
    return MeshData(mesh.positions.astype(np.float32), mesh.corner_verts, mesh.face_offsets)


@pytest.mark.parametrize(
    "mesh",
    [
        primitives.cube(2.0),
        moved(primitives.cylinder(48), random_rotation(8), [0.0, 5.0, 0.0]),
        primitives.uv_sphere(64, 32),
        single(moved(primitives.cube(0.4), random_rotation(9), [3.0, -1.0, 0.5])),
        single(moved(primitives.cylinder(256, radius=0.3, depth=2.0), random_rotation(10), [0.0, 0.0, 1.0])),
        single(slice_mesh(primitives.cylinder(64), (0.1, 0.0, 0.0), (1.0, 0.3, 0.2)).upper),
    ],
    ids=["cube", "tilted cylinder", "sphere", "float32 tilted box", "float32 tilted cylinder", "cut cylinder"],
)
def test_convex_meshes_are_one_part(mesh):
    parts = convex.convex_parts(mesh, quickhull.hull_volume)
    assert len(parts) == 1
    assert convex.concavity(mesh, quickhull.hull_volume) <= convex.CONCAVITY
    size = np.ptp(mesh.positions, axis=0).max()
    # A round mesh's reduced hull is inscribed: its vertices are inside within the sagitta (2.2% of a
    # sphere's radius at 256 directions).
    assert inside_any(parts, mesh.positions, ROUND_TOLERANCE * size).all()


def test_torus_parts_cover_it_and_hug_it():
    mesh = primitives.torus(96, 24)  # its full hull holds 1.84x its volume
    assert convex.concavity(mesh, quickhull.hull_volume) > 0.5
    parts = convex.convex_parts(mesh, quickhull.hull_volume)
    assert 4 <= len(parts) <= convex.MAX_PARTS
    assert inside_any(parts, mesh.positions, ROUND_TOLERANCE * 2.5).all()
    volume = volume_and_center(mesh)[0]
    hulls = sum(quickhull.hull_volume(p) for p in parts)
    assert hulls < 1.3 * volume
    # The hole stays open: the axis and a ring around it inside the hole are outside every part.
    angle = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    hole = np.concatenate(
        [
            np.column_stack([0.5 * np.cos(angle), 0.5 * np.sin(angle), np.zeros(24)]),
            [[0.0, 0.0, 0.0], [0.0, 0.0, 0.2], [0.0, 0.0, -0.2]],
        ]
    )
    assert not inside_any(parts, hole, 0.0).any()


def test_half_torus_piece_from_the_slicer_follows_its_arc():
    from blade_slice.core import slice_mesh

    piece = slice_mesh(primitives.torus(96, 24), (0.0, 0.0, 0.0), (1.0, 0.2, 0.1)).upper
    volume = volume_and_center(piece)[0]
    parts = convex.convex_parts(piece, quickhull.hull_volume)
    assert len(parts) >= 3
    assert sum(quickhull.hull_volume(p) for p in parts) < (1 + convex.CONCAVITY) * volume
    assert inside_any(parts, piece.positions, ROUND_TOLERANCE * 2.5).all()
    assert not inside_any(parts, np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.4, 0.0]]), 0.0).any()


def test_a_big_concave_mesh_is_decomposed_within_the_part_limit():
    mesh = primitives.torus(480, 240)  # 115,200 vertices
    parts = convex.convex_parts(mesh, quickhull.hull_volume, max_parts=6)
    assert len(parts) == 6
    assert all(4 <= len(p) <= convex.MAX_HULL_POINTS for p in parts)
    assert inside_any(parts, mesh.positions[::37], ROUND_TOLERANCE * 2.5).all()


def test_max_parts_one_gives_the_hull_and_a_sheet_is_one_part():
    assert len(convex.convex_parts(channel(), quickhull.hull_volume, max_parts=1)) == 1
    sheet = primitives.open_grid(6, 6)
    parts = convex.convex_parts(sheet, quickhull.hull_volume)
    assert len(parts) == 1
    assert quickhull.hull_volume(parts[0]) == 0.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"max_parts": 0}, "max_parts"),
        ({"max_concavity": -0.1}, "max_concavity"),
        ({"max_concavity": float("nan")}, "max_concavity"),
    ],
)
def test_bad_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        convex.convex_parts(channel(), quickhull.hull_volume, **kwargs)


def test_concavity_of_the_channel():
    # Hull 2 x 2 x 1 = 4, own volume 2.5.
    assert convex.concavity(channel(), quickhull.hull_volume) == pytest.approx(4.0 / 2.5 - 1.0, rel=1e-12)


# -- body volumes ------------------------------------------------------------


def test_points_span_a_volume_only_with_four_that_are_not_coplanar():
    tetrahedron = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert convex.spans_volume(tetrahedron)
    assert convex.spans_volume(tetrahedron * 1e-6 + 1e3)
    assert not convex.spans_volume(tetrahedron[:3])
    flat = np.random.default_rng(0).normal(size=(50, 3)) * [1.0, 1.0, 0.0]
    assert not convex.spans_volume(flat @ random_rotation(1).T)
    assert not convex.spans_volume(np.outer(np.linspace(0, 1, 9), [1.0, 2.0, 3.0]))
    assert not convex.spans_volume(np.full((5, 3), np.nan))


def test_a_closed_mesh_weighs_its_own_volume_an_open_one_its_hull():
    concave = primitives.c_prism()
    assert convex.solid_volume(concave, quickhull.hull_volume) == pytest.approx(volume_and_center(concave)[0])
    cube = primitives.cube(2.0)
    box = MeshData(cube.positions, cube.corner_verts[: cube.face_offsets[-2]], cube.face_offsets[:-1])
    assert convex.solid_volume(box, quickhull.hull_volume) == pytest.approx(8.0, rel=1e-12)
    sphere = primitives.uv_sphere(32, 16)
    open_sphere = MeshData(sphere.positions, sphere.corner_verts[: sphere.face_offsets[-2]], sphere.face_offsets[:-1])
    hull = quickhull.hull_volume(sphere.positions)
    assert 0.85 * hull < convex.solid_volume(open_sphere, quickhull.hull_volume) <= hull  # inscribed, and close
    assert convex.solid_volume(primitives.open_grid(), quickhull.hull_volume) == 0.0  # a sheet
