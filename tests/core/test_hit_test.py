"""Which objects a blade stroke hits: box candidates and mesh confirmation.

Hand-worked scenes (a row of cubes, objects behind the eye or beyond the
stroke's ends, a ring whose hole the stroke passes through, a big cube the
stroke stays inside of) in perspective, orthographic and camera-like views,
and random scenes checked against brute-force ray casting along the stroke.
"""

import math

import numpy as np
import pytest

from blade_slice.core.view.hit_test import candidate_mask, confirm_hit, confirm_hits, world_bound_boxes
from blade_slice.core.view.view_plane import StrokePlane, StrokeWedge, region_to_ray, stroke_wedge, world_to_region
from tests.support.mesh_batches import aabb_corners, pack_meshes
from tests.support.views import look_at, orthographic_projection, perspective_projection

WIDTH, HEIGHT = 800, 600
# Quads of a box in Blender's bound_box corner order.
BOX_QUADS = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [3, 2, 6, 7], [0, 3, 7, 4], [1, 2, 6, 5]]


class View:
    """A Blender-like viewport: the eye at `eye` looking at `target`."""

    def __init__(self, kind, eye=(0.0, -10.0, 0.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)):
        self.view = look_at(eye, target, up)
        self.is_perspective = kind in ("perspective", "camera")
        aspect = HEIGHT / WIDTH
        if kind == "perspective":
            winmat = perspective_projection(-0.05, 0.05, -0.05 * aspect, 0.05 * aspect, 0.1, 500.0)
        elif kind == "camera":  # off-centre, like a camera frame inside the region
            winmat = perspective_projection(-0.04, 0.07, -0.035, 0.045, 0.1, 500.0)
        elif kind == "ortho":  # Blender's ortho user views clip around the view location
            winmat = orthographic_projection(-8.0, 8.0, -8.0 * aspect, 8.0 * aspect, -30.0, 30.0)
        else:
            raise ValueError(kind)
        self.persmat = winmat @ self.view

    def pixel(self, point):
        return world_to_region(point, WIDTH, HEIGHT, self.persmat)

    def wedge(self, start, end):
        return stroke_wedge(start, end, WIDTH, HEIGHT, self.persmat, self.is_perspective, self.view)

    def wedge_through(self, start_point, end_point):
        return self.wedge(self.pixel(start_point), self.pixel(end_point))


def box_mesh(mins, maxs):
    """(positions, corner_verts, face_offsets) of a box made of 6 quads."""
    positions = aabb_corners([mins], [maxs])[0]
    return positions, np.ravel(BOX_QUADS), np.arange(0, 25, 4)


def torus_mesh(major, minor, matrix=np.eye(4), segments=24, rings=12):
    """A quad torus around local Z, moved by `matrix`."""
    u = np.repeat(np.linspace(0, 2 * math.pi, segments, endpoint=False), rings)
    v = np.tile(np.linspace(0, 2 * math.pi, rings, endpoint=False), segments)
    local = np.column_stack(
        [(major + minor * np.cos(v)) * np.cos(u), (major + minor * np.cos(v)) * np.sin(u), minor * np.sin(v)]
    )
    positions = local @ np.asarray(matrix)[:3, :3].T + np.asarray(matrix)[:3, 3]
    i, j = np.meshgrid(np.arange(segments), np.arange(rings), indexing="ij")
    i, j = i.ravel(), j.ravel()
    quads = np.column_stack(
        [
            i * rings + j,
            ((i + 1) % segments) * rings + j,
            ((i + 1) % segments) * rings + (j + 1) % rings,
            i * rings + (j + 1) % rings,
        ]
    )
    return positions, quads.ravel(), np.arange(0, 4 * len(quads) + 1, 4)


def world_aabb(positions):
    return aabb_corners([positions.min(axis=0)], [positions.max(axis=0)])


def cube_row(count=9, spacing=1.0, size=0.8):
    """Cubes along X through the origin: (meshes, boxes, centres)."""
    centres = [np.array([spacing * (k - count // 2), 0.0, 0.0]) for k in range(count)]
    meshes = [box_mesh(c - size / 2, c + size / 2) for c in centres]
    boxes = np.concatenate([world_aabb(m[0]) for m in meshes])
    return meshes, boxes, centres


def hits(wedge, meshes, boxes):
    candidates = candidate_mask(wedge, boxes)
    confirmed = confirm_hits(wedge, pack_meshes(meshes))
    return set(np.flatnonzero(candidates)), set(np.flatnonzero(confirmed))


@pytest.mark.parametrize("kind", ("perspective", "camera", "ortho"))
def test_a_stroke_across_part_of_a_row_hits_exactly_the_crossed_cubes(kind):
    meshes, boxes, _ = cube_row()
    view = View(kind)
    # From the gap between cubes 1 and 2 to the gap between 5 and 6, slightly
    # tilted: the plane goes through every cube, the stroke only through 2-5.
    # Ends on the cubes' far side, so that in perspective the end rays stay in
    # the gaps all the way through the row's depth.
    wedge = view.wedge_through((-2.5, 0.4, 0.1), (1.5, 0.4, -0.05))
    candidates, confirmed = hits(wedge, meshes, boxes)
    assert candidates == confirmed == {2, 3, 4, 5}
    plane_crosses = {k for k, m in enumerate(meshes) if np.ptp(np.sign(wedge.plane.signed_distance(m[0]))) == 2}
    assert plane_crosses == set(range(9))


@pytest.mark.parametrize("kind", ("perspective", "camera", "ortho"))
def test_a_vertical_stroke_hits_only_the_cube_under_it(kind):
    meshes, boxes, centres = cube_row()
    view = View(kind)
    top, bottom = centres[6] + (0.1, -0.4, 1.0), centres[6] + (-0.1, -0.4, -1.0)
    candidates, confirmed = hits(view.wedge_through(top, bottom), meshes, boxes)
    assert candidates == confirmed == {6}


@pytest.mark.parametrize("kind", ("perspective", "camera"))
def test_objects_behind_the_eye_are_not_hit_in_perspective(kind):
    view = View(kind)
    wedge = view.wedge_through((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    # Behind the eye (at y = -10), on the plane and inside the mirrored wedge.
    behind = [box_mesh(np.array([x - 0.5, -20.5, -0.5]), np.array([x + 0.5, -19.5, 0.5])) for x in (-0.5, 0.5)]
    boxes = np.concatenate([world_aabb(m[0]) for m in behind])
    assert all(np.ptp(np.sign(wedge.plane.signed_distance(m[0]))) == 2 for m in behind)
    candidates, confirmed = hits(wedge, behind, boxes)
    assert candidates == confirmed == set()
    # A box around the eye reaches into the wedge in front of it.
    around = box_mesh(np.array([-0.5, -10.5, -0.5]), np.array([0.5, -9.0, 0.5]))
    assert hits(wedge, [around], world_aabb(around[0])) == ({0}, {0})


def test_ortho_hits_behind_the_view_location_up_to_the_near_clip():
    view = View("ortho")  # clips 30 units either side of the eye at y = -10
    wedge = view.wedge_through((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    in_clip = box_mesh(np.array([-0.5, -35.0, -0.5]), np.array([0.5, -34.0, 0.5]))
    past_clip = box_mesh(np.array([-0.5, -45.0, -0.5]), np.array([0.5, -44.0, 0.5]))
    boxes = np.concatenate([world_aabb(in_clip[0]), world_aabb(past_clip[0])])
    assert hits(wedge, [in_clip, past_clip], boxes) == ({0}, {0})


@pytest.mark.parametrize("kind", ("perspective", "ortho"))
def test_a_stroke_inside_a_low_poly_cube_outline_still_hits_it(kind):
    cube = box_mesh(np.full(3, -2.0), np.full(3, 2.0))
    view = View(kind)
    wedge = view.wedge_through((-0.3, -2.0, 0.2), (0.4, -2.0, 0.1))
    # No vertex and no edge crossing lies inside the wedge: only clipping the
    # face cuts against the wedge finds the hit.
    positions, corner_verts, face_offsets = cube
    d = wedge.plane.signed_distance(positions)
    edges = {tuple(sorted(e)) for q in BOX_QUADS for e in zip(q, q[1:] + q[:1])}
    crossings = [
        positions[a] + d[a] / (d[a] - d[b]) * (positions[b] - positions[a])
        for a, b in edges
        if (d[a] > 0) != (d[b] > 0)
    ]
    inside = [np.all(wedge.bounds[:, :3] @ p + wedge.bounds[:, 3] >= 0) for p in crossings]
    assert crossings and not any(inside)
    assert confirm_hit(wedge, positions, corner_verts, face_offsets)
    assert candidate_mask(wedge, world_aabb(positions))[0]


@pytest.mark.parametrize("kind", ("perspective", "ortho"))
def test_a_stroke_through_a_ring_hole_misses_the_ring(kind):
    # A torus facing the camera: its box is crossed, but inside the wedge the
    # plane only passes through the hole.
    facing = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)
    ring = torus_mesh(2.0, 0.3, facing)
    view = View(kind)
    box = world_aabb(ring[0])
    through_hole = view.wedge_through((-1.0, 0.0, 0.3), (1.0, 0.0, -0.3))
    assert candidate_mask(through_hole, box)[0]
    assert not confirm_hit(through_hole, *ring)
    across = view.wedge_through((-1.0, 0.0, 0.3), (3.0, 0.0, -0.3))
    assert confirm_hit(across, *ring)


def exact_wedge():
    """Plane z = 0 with the strip |x| <= 2 and y >= -5, built by hand (exact numbers)."""
    bounds = np.array([[1.0, 0.0, 0.0, 2.0], [-1.0, 0.0, 0.0, 2.0], [0.0, 1.0, 0.0, 5.0]])
    return StrokeWedge(StrokePlane(np.zeros(3), np.array([0.0, 0.0, 1.0])), bounds)


def test_touching_the_plane_is_not_a_split():
    wedge = exact_wedge()
    resting = box_mesh(np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 1.0]))
    hanging = box_mesh(np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 0.0]))
    straddling = box_mesh(np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0]))
    assert not confirm_hit(wedge, *resting)
    assert not confirm_hit(wedge, *hanging)
    assert confirm_hit(wedge, *straddling)
    boxes = np.concatenate([world_aabb(m[0]) for m in (resting, hanging, straddling)])
    assert list(candidate_mask(wedge, boxes)) == [False, False, True]


def test_a_face_spanning_the_whole_wedge_is_hit():
    # One long thin quad crossing z = 0 with both crossing points outside the
    # strip, on opposite sides: its cut segment passes through the strip.
    positions = np.array([[-9.0, 0.0, -1.0], [9.0, 0.0, -1.0], [9.0, 0.0, 1.0], [-9.0, 0.0, 1.0]])
    assert confirm_hit(exact_wedge(), positions, [0, 1, 2, 3], [0, 4])
    # Beside the strip on one side only: missed.
    assert not confirm_hit(exact_wedge(), positions + (12.0, 0.0, 0.0), [0, 1, 2, 3], [0, 4])
    # Below the near bound (y < -5).
    assert not confirm_hit(exact_wedge(), positions - (0.0, 6.0, 0.0), [0, 1, 2, 3], [0, 4])


def test_concave_face_counts_as_its_convex_hull():
    # A U-shaped face whose notch holds the strip: the plane's cut through the
    # face's hull crosses the strip although the face itself does not.
    u_shape = np.array(
        [[-6, 0, -1], [6, 0, -1], [6, 0, 1], [3, 0, 1], [3, 0, -0.5], [-3, 0, -0.5], [-3, 0, 1], [-6, 0, 1]],
        dtype=float,
    )
    assert confirm_hit(exact_wedge(), u_shape + (0, 0, 0.75), np.arange(8), [0, 8])


def test_meshes_without_faces_are_never_hit():
    positions = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    assert not confirm_hit(exact_wedge(), positions, np.zeros(0, dtype=int), [0])
    assert list(confirm_hits(exact_wedge(), pack_meshes([]))) == []


def test_confirm_in_local_space_matches_world_space():
    rng = np.random.default_rng(3)
    view = View("camera", eye=(3.0, -12.0, 4.0), target=(0.0, 0.0, 0.5))
    for _ in range(30):
        matrix = np.eye(4)
        matrix[:3, :3] = rng.normal(size=(3, 3))  # any affine map: shear, mirror, non-uniform scale
        matrix[:3, 3] = rng.uniform(-2.0, 2.0, 3)
        local = torus_mesh(1.0, 0.3, segments=10, rings=6)
        world = local[0] @ matrix[:3, :3].T + matrix[:3, 3]
        start, end = rng.uniform((0, 0), (WIDTH, HEIGHT)), rng.uniform((0, 0), (WIDTH, HEIGHT))
        wedge = view.wedge(start, end)
        assert confirm_hit(wedge, *local, matrix_world=matrix) == confirm_hit(wedge, world, *local[1:])


def test_world_bound_boxes_transform_local_corners():
    rng = np.random.default_rng(4)
    local = aabb_corners(rng.uniform(-2, 0, (5, 3)), rng.uniform(0, 2, (5, 3)))
    matrices = np.tile(np.eye(4), (5, 1, 1))
    matrices[:, :3, :] = rng.normal(size=(5, 3, 4))
    world = world_bound_boxes(local, matrices)
    for box, corners, matrix in zip(world, local, matrices):
        np.testing.assert_allclose(box, (matrix @ np.column_stack([corners, np.ones(8)]).T).T[:, :3])


def test_aabb_corners_use_blender_bound_box_order():
    corners = aabb_corners([[0.0, 0.0, 0.0]], [[1.0, 2.0, 3.0]])[0]
    expected = [[0, 0, 0], [0, 0, 3], [0, 2, 3], [0, 2, 0], [1, 0, 0], [1, 0, 3], [1, 2, 3], [1, 2, 0]]
    np.testing.assert_array_equal(corners, expected)


def test_bad_shapes_raise_value_errors():
    wedge = exact_wedge()
    with pytest.raises(ValueError, match="boxes"):
        candidate_mask(wedge, np.zeros((3, 4, 3)))
    with pytest.raises(ValueError, match="positions"):
        confirm_hit(wedge, np.zeros((4, 2)), [0, 1, 2], [0, 3])
    with pytest.raises(ValueError, match="face_offsets"):
        confirm_hit(wedge, np.zeros((4, 3)), [0, 1, 2], [0, 4])
    with pytest.raises(ValueError, match="past the positions"):
        confirm_hit(wedge, np.zeros((3, 3)), [0, 1, 3], [0, 3])
    with pytest.raises(ValueError, match="3 corners"):
        confirm_hit(wedge, np.zeros((3, 3)), [0, 1, 2, 0], [0, 2, 4])
    with pytest.raises(ValueError, match="matrix_world"):
        confirm_hit(wedge, np.zeros((3, 3)), [0, 1, 2], [0, 3], matrix_world=np.eye(3))
    with pytest.raises(ValueError, match="below"):
        aabb_corners([[1.0, 0.0, 0.0]], [[0.0, 1.0, 1.0]])


def triangles_of(mesh):
    positions, corner_verts, face_offsets = mesh
    tris = []
    for start, stop in zip(face_offsets[:-1], face_offsets[1:]):
        face = corner_verts[start:stop]
        tris += [(face[0], face[k], face[k + 1]) for k in range(1, len(face) - 1)]
    return positions[np.array(tris)]


def rays_hit(origins, directions, triangles):
    """(R,) bool: whether rays (from `origins`, t >= 0) hit any triangle (Moller-Trumbore)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    e1, e2 = b - a, c - a
    p = np.cross(directions[:, None], e2[None])
    det = np.einsum("rtk,tk->rt", p, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = origins[:, None] - a[None]
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, e1[None])
        v = np.einsum("rk,rtk->rt", directions, q) * inv
        t = np.einsum("rtk,tk->rt", q, e2) * inv
    return np.any((np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0), axis=1)


def rays_along_stroke(view, wedge, start, end, lo, hi, count):
    """Rays through pixels from `lo` to `hi` along the stroke, starting on the near clip plane."""
    s = np.linspace(lo, hi, count)[:, None]
    pixels = start + s * (end - start)
    origins, directions = region_to_ray(
        pixels[:, 0], pixels[:, 1], WIDTH, HEIGHT, view.persmat, view.is_perspective, view.view
    )
    near = wedge.bounds[2]
    t = -(origins @ near[:3] + near[3]) / (directions @ near[:3])
    return origins + t[:, None] * directions, directions


@pytest.mark.parametrize("kind", ("perspective", "camera", "ortho"))
@pytest.mark.parametrize("seed", range(4))
def test_random_scenes_agree_with_ray_casting_along_the_stroke(kind, seed):
    rng = np.random.default_rng([seed, len(kind)])
    target = rng.uniform(-1.0, 1.0, 3)
    eye = target + rng.normal(size=3) * 4.0
    view = View(kind, eye=eye, target=target, up=rng.normal(size=3))
    # Meshes spread through the view, and a few mirrored behind the eye.
    pixels = rng.uniform((0, 0), (WIDTH, HEIGHT), (12, 2))
    origins, directions = region_to_ray(
        pixels[:, 0], pixels[:, 1], WIDTH, HEIGHT, view.persmat, view.is_perspective, view.view
    )
    depth = rng.uniform(1.0, 14.0, 12) * np.where(np.arange(12) < 3, -1.0, 1.0)
    if not view.is_perspective:
        depth += 30.0  # ortho rays start on the near clip plane, 30 behind the eye
    meshes = []
    for centre in origins + depth[:, None] * directions:
        matrix = np.eye(4)
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        matrix[:3, :3] = q * rng.uniform(0.3, 1.5, 3)
        matrix[:3, 3] = centre
        meshes.append(torus_mesh(1.0, rng.uniform(0.2, 0.6), matrix, segments=12, rings=6))
    boxes = np.concatenate([world_aabb(m[0]) for m in meshes])
    checked_hits = checked_misses = 0
    for _ in range(8):
        start, end = rng.uniform((0, 0), (WIDTH, HEIGHT)), rng.uniform((0, 0), (WIDTH, HEIGHT))
        wedge = view.wedge(start, end)
        confirmed = confirm_hits(wedge, pack_meshes(meshes))
        candidates = candidate_mask(wedge, boxes)
        assert np.all(candidates[confirmed])  # candidates are a superset
        length = np.hypot(*(end - start))
        margin = 2.0 / length  # pixels either side of the stroke's ends
        inner = rays_along_stroke(view, wedge, start, end, 0.0, 1.0, int(2 * length))
        outer = rays_along_stroke(view, wedge, start, end, -margin, 1.0 + margin, int(2 * length))
        for k in np.flatnonzero(candidates):
            # Rays in the plane can only hit the triangles that the plane crosses.
            triangles = triangles_of(meshes[k])
            sides = np.sign(wedge.plane.signed_distance(triangles))
            triangles = triangles[sides.min(axis=1) != sides.max(axis=1)]
            if rays_hit(*inner, triangles).any():
                assert confirmed[k]
                checked_hits += 1
            elif not rays_hit(*outer, triangles).any():
                assert not confirmed[k]
                checked_misses += 1
    assert checked_hits >= 5 and checked_misses >= 2
