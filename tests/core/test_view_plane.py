"""View math for blade strokes: rays, stroke planes and wedges, stroke rotation.

Views are built here with Blender's conventions (look-at view matrix,
`perspective_m4` / `orthographic_m4` projections, off-centre frustums for
camera views) and random orientations, so every property is checked in
perspective, orthographic and camera-like views at any view rotation.
"""

import math

import numpy as np
import pytest

from blade_slice.core.view.view_plane import (
    MIN_STROKE_PIXELS,
    StrokeTooShortError,
    region_to_ray,
    rotate_stroke,
    stroke_plane,
    stroke_wedge,
    world_to_region,
)
from tests.support.views import look_at, orthographic_projection, perspective_projection

KINDS = ("perspective", "ortho", "camera", "camera_ortho")
SEEDS = range(12)


def random_view(kind, seed):
    """(width, height, view_matrix, perspective_matrix, is_perspective, is_camera_view)."""
    rng = np.random.default_rng([KINDS.index(kind), seed])
    width, height = int(rng.integers(200, 2000)), int(rng.integers(200, 1200))
    target = rng.uniform(-5.0, 5.0, 3)
    away = rng.normal(size=3)
    eye = target + away / np.linalg.norm(away) * rng.uniform(3.0, 30.0)
    up = rng.normal(size=3)  # any up: random roll
    view = look_at(eye, target, up)
    aspect = height / width
    # Camera views frame the camera inside the region: an off-centre frustum.
    shift = rng.uniform(-0.3, 0.3, 2) if kind.startswith("camera") else np.zeros(2)
    if kind in ("perspective", "camera"):
        near, far = rng.uniform(0.01, 0.5), rng.uniform(100.0, 1000.0)
        half = near * math.tan(rng.uniform(0.2, 1.2))
        left, right = (shift[0] - 1.0) * half, (shift[0] + 1.0) * half
        bottom, top = (shift[1] - 1.0) * half * aspect, (shift[1] + 1.0) * half * aspect
        winmat = perspective_projection(left, right, bottom, top, near, far)
    else:
        half = rng.uniform(2.0, 20.0)
        left, right = (shift[0] - 1.0) * half, (shift[0] + 1.0) * half
        bottom, top = (shift[1] - 1.0) * half * aspect, (shift[1] + 1.0) * half * aspect
        # Blender's ortho user views clip symmetrically around the view.
        near, far = (-500.0, 500.0) if kind == "ortho" else (0.1, 200.0)
        winmat = orthographic_projection(left, right, bottom, top, near, far)
    return (
        width,
        height,
        view,
        winmat @ view,
        kind in ("perspective", "camera"),
        kind.startswith("camera"),
    )


def random_stroke(rng, width, height):
    while True:
        start = rng.uniform((0, 0), (width, height))
        end = rng.uniform((0, 0), (width, height))
        if np.hypot(*(end - start)) > 20.0:
            return start, end


def assert_on_plane(plane, points, scale):
    distance = plane.signed_distance(points)
    np.testing.assert_allclose(distance, 0.0, atol=1e-9 * scale)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_points_on_a_ray_project_back_to_its_pixel(kind, seed):
    width, height, view, persmat, is_persp, is_camera = random_view(kind, seed)
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0, width, 25), rng.uniform(0, height, 25)
    origin, direction = region_to_ray(x, y, width, height, persmat, is_persp, view, is_camera_view=is_camera)
    assert origin.shape == direction.shape == (25, 3)
    np.testing.assert_allclose(np.linalg.norm(direction, axis=1), 1.0)
    for t in (0.5, 3.0, 40.0):
        pixels = world_to_region(origin + t * direction, width, height, persmat)
        np.testing.assert_allclose(pixels, np.column_stack([x, y]), atol=1e-6 * max(width, height))


@pytest.mark.parametrize("kind", KINDS)
def test_ray_origins_follow_view3d_utils(kind):
    width, height, view, persmat, is_persp, is_camera = random_view(kind, 0)
    origin, direction = region_to_ray(
        [0, width, 17],
        [0, height, 300],
        width,
        height,
        persmat,
        is_persp,
        view,
        is_camera_view=is_camera,
    )
    viewinv = np.linalg.inv(view)
    if is_persp:
        np.testing.assert_allclose(origin, np.tile(viewinv[:3, 3], (3, 1)))
    else:
        np.testing.assert_allclose(direction, np.tile(-viewinv[:3, 2], (3, 1)), atol=1e-12)
        clip = np.column_stack([origin, np.ones(3)]) @ persmat.T
        # On the near clip plane, or mid clip range in camera view.
        np.testing.assert_allclose(clip[:, 2], 0.0 if is_camera else -1.0, atol=1e-9)


def test_scalar_pixel_gives_single_ray():
    width, height, view, persmat, is_persp, _ = random_view("perspective", 1)
    origin, direction = region_to_ray(10, 20, width, height, persmat, is_persp, view)
    assert origin.shape == direction.shape == (3,)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_plane_contains_both_stroke_rays(kind, seed):
    width, height, view, persmat, is_persp, is_camera = random_view(kind, seed)
    rng = np.random.default_rng(100 + seed)
    start, end = random_stroke(rng, width, height)
    plane = stroke_plane(start, end, width, height, persmat, is_persp, view)
    np.testing.assert_allclose(np.linalg.norm(plane.normal), 1.0)
    origins, directions = region_to_ray(
        [start[0], end[0]],
        [start[1], end[1]],
        width,
        height,
        persmat,
        is_persp,
        view,
        is_camera_view=is_camera,
    )
    depths = np.array([0.0, 1.0, 10.0, 100.0])[:, None, None]
    points = origins + depths * directions
    assert_on_plane(plane, points.reshape(-1, 3), scale=1.0 + np.abs(points).max())
    # Points anywhere on the screen line between the ends too.
    middle = start + 0.3 * (end - start)
    origin, direction = region_to_ray(*middle, width, height, persmat, is_persp, view)
    assert_on_plane(plane, origin + 7.0 * direction, scale=1.0 + np.abs(origin).max())
    viewinv = np.linalg.inv(view)
    if is_persp:
        assert_on_plane(plane, viewinv[:3, 3], scale=1.0 + np.abs(viewinv[:3, 3]).max())
    else:
        assert abs(plane.normal @ viewinv[:3, 2]) < 1e-9


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", range(6))
def test_normal_points_right_of_the_stroke(kind, seed):
    width, height, view, persmat, is_persp, _ = random_view(kind, seed)
    rng = np.random.default_rng(200 + seed)
    start, end = random_stroke(rng, width, height)
    plane = stroke_plane(start, end, width, height, persmat, is_persp, view)
    along = (end - start) / np.hypot(*(end - start))
    right = np.array([along[1], -along[0]])
    middle = (start + end) / 2.0
    for side, sign in ((right, 1.0), (-right, -1.0)):
        origin, direction = region_to_ray(*(middle + 15.0 * side), width, height, persmat, is_persp, view)
        assert sign * plane.signed_distance(origin + 5.0 * direction) > 0.0


def test_normal_on_a_hand_worked_front_view():
    # Eye at -Y looking at the origin, Z up: a stroke from left to right
    # across the screen cuts horizontally; right of it (below) is -Z.
    view = look_at((0.0, -10.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    persmat = perspective_projection(-0.1, 0.1, -0.075, 0.075, 0.1, 100.0) @ view
    plane = stroke_plane((100, 300), (700, 300), 800, 600, persmat, True, view)
    np.testing.assert_allclose(plane.normal, (0.0, 0.0, -1.0), atol=1e-12)
    np.testing.assert_allclose(plane.point, (0.0, -10.0, 0.0), atol=1e-12)
    # Drawn top to bottom at the centre: a vertical cut, right of it is -X.
    plane = stroke_plane((400, 500), (400, 100), 800, 600, persmat, True, view)
    np.testing.assert_allclose(plane.normal, (-1.0, 0.0, 0.0), atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", range(6))
def test_normal_matches_blender_bisect_construction(kind, seed):
    # editmesh_bisect.cc: plane_no = cross(view vector at start, world delta
    # of the line at the view's depth).
    width, height, view, persmat, is_persp, _ = random_view(kind, seed)
    rng = np.random.default_rng(300 + seed)
    start, end = random_stroke(rng, width, height)
    plane = stroke_plane(start, end, width, height, persmat, is_persp, view)
    origins, directions = region_to_ray([start[0], end[0]], [start[1], end[1]], width, height, persmat, is_persp, view)
    forward = -np.linalg.inv(view)[:3, 2]
    depth_point = np.linalg.inv(view)[:3, 3] + 6.0 * forward
    at_depth = origins + directions * (((depth_point - origins) @ forward) / (directions @ forward))[:, None]
    bisect_normal = np.cross(directions[0], at_depth[1] - at_depth[0])
    bisect_normal /= np.linalg.norm(bisect_normal)
    assert abs(abs(bisect_normal @ plane.normal) - 1.0) < 1e-9


@pytest.mark.parametrize("kind", KINDS)
def test_plane_point_is_the_start_at_the_depth_point(kind):
    width, height, view, persmat, is_persp, _ = random_view(kind, 3)
    rng = np.random.default_rng(7)
    start, end = random_stroke(rng, width, height)
    viewinv = np.linalg.inv(view)
    depth_point = viewinv[:3, 3] - 8.0 * viewinv[:3, 2] + rng.normal(size=3)
    plane = stroke_plane(start, end, width, height, persmat, is_persp, view, depth_point=depth_point)
    np.testing.assert_allclose(world_to_region(plane.point, width, height, persmat), start, atol=1e-6)
    forward = -viewinv[:3, 2]
    assert abs((plane.point - depth_point) @ forward) < 1e-9 * (1.0 + np.abs(depth_point).max())
    default = stroke_plane(start, end, width, height, persmat, is_persp, view)
    assert abs((default.point - viewinv[:3, 3]) @ forward) < 1e-9 * (1.0 + np.abs(viewinv).max())
    if is_persp:
        np.testing.assert_allclose(default.point, viewinv[:3, 3], atol=1e-9)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", range(6))
def test_wedge_bounds_are_the_end_rays_and_near_clip(kind, seed):
    width, height, view, persmat, is_persp, _ = random_view(kind, seed)
    rng = np.random.default_rng(400 + seed)
    start, end = random_stroke(rng, width, height)
    wedge = stroke_wedge(start, end, width, height, persmat, is_persp, view)
    assert wedge.rows.shape == (4, 4)
    np.testing.assert_allclose(np.linalg.norm(wedge.bounds[:, :3], axis=1), 1.0)
    along = (end - start) / np.hypot(*(end - start))

    persinv = np.linalg.inv(persmat)

    def ray_point(pixel, t, ndc_z=-1.0):
        """The point `t` along the ray through `pixel` from its NDC depth `ndc_z`."""
        ndc = np.append(2.0 * np.asarray(pixel) / (width, height) - 1.0, (ndc_z, 1.0))
        clip = persinv @ ndc
        _, direction = region_to_ray(*pixel, width, height, persmat, is_persp, view)
        return clip[:3] / clip[3] + t * direction

    def values(point):
        return wedge.bounds[:, :3] @ point + wedge.bounds[:, 3]

    for t in (0.0, 2.0, 50.0):
        v = values(ray_point(start, t))
        assert abs(v[0]) < 1e-7 * (1.0 + t)
        v = values(ray_point(end, t))
        assert abs(v[1]) < 1e-7 * (1.0 + t)
    for t in (0.5, 50.0):
        assert np.all(values(ray_point((start + end) / 2.0, t)) > 0.0)
        assert values(ray_point(start - 5.0 * along, t))[0] < 0.0
        assert values(ray_point(end + 5.0 * along, t))[1] < 0.0
    middle = (start + end) / 2.0
    for ndc_z in (-0.99, 0.0, 0.99):
        assert values(ray_point(middle, 0.0, ndc_z))[2] > 0.0
    assert values(ray_point(middle, 0.0, -1.01))[2] < 0.0  # before the near clip


def test_perspective_wedge_excludes_the_plane_behind_the_eye():
    width, height, view, persmat, is_persp, _ = random_view("perspective", 5)
    rng = np.random.default_rng(5)
    start, end = random_stroke(rng, width, height)
    wedge = stroke_wedge(start, end, width, height, persmat, is_persp, view)
    eye = np.linalg.inv(view)[:3, 3]
    origins, directions = region_to_ray([start[0], end[0]], [start[1], end[1]], width, height, persmat, is_persp, view)
    # Mirror images of the wedge's points through the eye lie on the plane but behind.
    for s, t in ((1.0, 1.0), (3.0, 0.2), (0.0, 2.0)):
        behind = eye - s * directions[0] - t * directions[1]
        assert_on_plane(wedge.plane, behind, scale=1.0 + np.abs(behind).max())
        values = wedge.bounds[:, :3] @ behind + wedge.bounds[:, 3]
        assert np.any(values < 0.0)


def test_stroke_too_short_raises_a_value_error():
    width, height, view, persmat, is_persp, _ = random_view("perspective", 0)
    for end in ((100, 100), (102, 101), (100 + MIN_STROKE_PIXELS - 0.01, 100)):
        with pytest.raises(StrokeTooShortError, match="px long"):
            stroke_plane((100, 100), end, width, height, persmat, is_persp, view)
    assert issubclass(StrokeTooShortError, ValueError)
    stroke_plane((100, 100), (100 + MIN_STROKE_PIXELS, 100), width, height, persmat, is_persp, view)
    with pytest.raises(StrokeTooShortError):
        stroke_plane((100, 100), (110, 100), width, height, persmat, is_persp, view, min_length=20)


def test_bad_view_input_raises_value_errors():
    width, height, view, persmat, is_persp, _ = random_view("perspective", 0)
    stroke = ((10, 10), (200, 50))
    with pytest.raises(ValueError, match="region size"):
        stroke_plane(*stroke, 0, height, persmat, is_persp, view)
    with pytest.raises(ValueError, match="4x4"):
        stroke_plane(*stroke, width, height, persmat[:3], is_persp, view)
    with pytest.raises(ValueError, match="start"):
        stroke_plane((np.nan, 1), (5, 5), width, height, persmat, is_persp, view)
    with pytest.raises(ValueError, match="not invertible"):
        region_to_ray(1, 1, width, height, np.zeros((4, 4)), True, view)
    with pytest.raises(ValueError, match="degenerate"):
        stroke_plane(*stroke, width, height, np.zeros((4, 4)), is_persp, view)
    with pytest.raises(ValueError, match="depth_point"):
        stroke_plane(*stroke, width, height, persmat, is_persp, view, depth_point=(1, 2))


def test_rotate_stroke_about_its_midpoint():
    start, end = rotate_stroke((100.0, 50.0), (110.0, 50.0), math.pi / 2.0)
    np.testing.assert_allclose(start, (105.0, 45.0), atol=1e-12)  # counter-clockwise, y up
    np.testing.assert_allclose(end, (105.0, 55.0), atol=1e-12)


def test_rotate_stroke_keeps_length_and_turns_by_the_angle():
    rng = np.random.default_rng(0)
    for _ in range(20):
        start, end = rng.uniform(0, 1000, 2), rng.uniform(0, 1000, 2)
        angle = rng.uniform(-7.0, 7.0)
        new_start, new_end = rotate_stroke(start, end, angle)
        np.testing.assert_allclose((new_start + new_end) / 2.0, (start + end) / 2.0)
        np.testing.assert_allclose(np.hypot(*(new_end - new_start)), np.hypot(*(end - start)))
        turned = math.atan2(*(new_end - new_start)[::-1]) - math.atan2(*(end - start)[::-1])
        assert abs(math.remainder(turned - angle, 2.0 * math.pi)) < 1e-9
        twice = rotate_stroke(*rotate_stroke(start, end, angle), angle)
        np.testing.assert_allclose(twice, rotate_stroke(start, end, 2.0 * angle), atol=1e-9)


def test_rotate_stroke_about_a_pivot():
    pivot = np.array([300.0, 200.0])
    start, end = np.array([100.0, 100.0]), np.array([150.0, 400.0])
    new_start, new_end = rotate_stroke(start, end, 0.7, pivot=pivot)
    for old, new in ((start, new_start), (end, new_end)):
        np.testing.assert_allclose(np.hypot(*(new - pivot)), np.hypot(*(old - pivot)))
    np.testing.assert_allclose(rotate_stroke(start, end, 2.0 * math.pi, pivot=pivot), (start, end))


def test_rotated_strokes_all_contain_the_midpoint_ray():
    width, height, view, persmat, is_persp, _ = random_view("camera", 2)
    start, end = np.array([200.0, 150.0]), np.array([500.0, 180.0])
    origin, direction = region_to_ray(*((start + end) / 2.0), width, height, persmat, is_persp, view)
    normals = []
    for step in range(8):
        plane = stroke_plane(*rotate_stroke(start, end, step * 0.4), width, height, persmat, is_persp, view)
        assert_on_plane(plane, origin + 10.0 * direction, scale=1.0 + np.abs(origin).max())
        normals.append(plane.normal)
    assert len({tuple(np.round(n, 6)) for n in normals}) == 8


def test_look_at_maps_eye_to_origin_and_target_ahead():
    eye, target = np.array([1.0, 2.0, 3.0]), np.array([4.0, -2.0, 3.0])
    view = look_at(eye, target)
    np.testing.assert_allclose(view @ np.append(eye, 1.0), (0, 0, 0, 1), atol=1e-12)
    np.testing.assert_allclose(view @ np.append(target, 1.0), (0, 0, -5.0, 1), atol=1e-12)
    np.testing.assert_allclose(view[:3, :3] @ view[:3, :3].T, np.eye(3), atol=1e-12)
    assert view[1, 2] > 0.0  # world +Z is up on screen
    with pytest.raises(ValueError):
        look_at(eye, eye + (0, 0, 1), up=(0, 0, 1))


@pytest.mark.parametrize("project", (perspective_projection, orthographic_projection))
def test_projections_map_the_frustum_corners_to_the_clip_cube(project):
    left, right, bottom, top, near, far = -0.3, 0.5, -0.2, 0.25, 0.5, 40.0
    matrix = project(left, right, bottom, top, near, far)
    scale = far / near if project is perspective_projection else 1.0
    corners = {
        (-1, -1, -1): (left, bottom, -near),
        (1, 1, -1): (right, top, -near),
        (1, -1, 1): (right * scale, bottom * scale, -far),
    }
    for ndc, point in corners.items():
        clip = matrix @ np.append(point, 1.0)
        np.testing.assert_allclose(clip[:3] / clip[3], ndc, atol=1e-12)
    with pytest.raises(ValueError):
        project(1, 1, 0, 1, 0.1, 10)
