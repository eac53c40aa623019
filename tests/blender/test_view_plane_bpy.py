"""View math against Blender's own: `bpy_extras.view3d_utils` and real objects.

The perspective view is the startup screen's real VIEW_3D region_3d. Headless,
a region_3d cannot be switched to ortho or camera view: its matrices are only
recomputed when the viewport draws, and `RegionView3D.update()` crashes
Blender in background mode (measured with bpy 5.0.1). Ortho and camera views
are therefore stand-in region_3ds carrying the matrices Blender computes for
the scene camera (`Object.calc_matrix_camera`, perspective and orthographic),
with the `view_perspective` that view3d_utils reads ('ORTHO' or 'CAMERA').
"""

from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from bpy_extras import view3d_utils  # noqa: E402

from blade_slice.core.view.hit_test import candidate_mask, confirm_hit, world_bound_boxes  # noqa: E402
from blade_slice.core.view.view_plane import region_to_ray, stroke_plane, stroke_wedge  # noqa: E402
from tests.support.views import view_args  # noqa: E402

VIEW_KINDS = ("viewport", "ortho", "camera", "camera_ortho")
# In perspective the view vector is the difference of the eye (from the view
# matrix) and a point unprojected by the perspective matrix about 1 cm away
# (the startup viewport's near clip is 1 cm), some 20 m from the origin.
# view3d_utils does this in float32 (mathutils), we in float64, and the two
# float32 matrices agree on the eye only to float32 rounding: directions
# agree to ~1e-4.
DIRECTION_TOLERANCE = 3e-4


@pytest.fixture
def startup():
    """The startup file's 3D viewport (its camera and cube too), fresh for each test."""
    bpy.ops.wm.read_factory_settings(use_empty=False)
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return SimpleNamespace(region=region, region_3d=area.spaces.active.region_3d)


def camera_view(region, camera_type, view_perspective):
    """A stand-in (region, region_3d) looking through the scene camera."""
    camera = bpy.context.scene.camera
    camera.data.type = camera_type
    depsgraph = bpy.context.evaluated_depsgraph_get()
    winmat = camera.calc_matrix_camera(depsgraph, x=region.width, y=region.height)
    view_matrix = camera.matrix_world.inverted()
    region_3d = SimpleNamespace(
        view_matrix=view_matrix,
        perspective_matrix=winmat @ view_matrix,
        is_perspective=camera_type == "PERSP",
        view_perspective=view_perspective,
    )
    return SimpleNamespace(width=region.width, height=region.height), region_3d


@pytest.fixture(params=VIEW_KINDS)
def view(request, startup):
    if request.param == "viewport":
        return startup.region, startup.region_3d
    camera_type, view_perspective = {
        "ortho": ("ORTHO", "ORTHO"),
        "camera": ("PERSP", "CAMERA"),
        "camera_ortho": ("ORTHO", "CAMERA"),
    }[request.param]
    return camera_view(startup.region, camera_type, view_perspective)


def test_startup_viewport_is_perspective(startup):
    assert startup.region_3d.is_perspective and startup.region_3d.view_perspective == "PERSP"


def test_rays_match_view3d_utils(view):
    region, region_3d = view
    rng = np.random.default_rng(0)
    grid = np.stack(np.meshgrid(np.linspace(0, region.width, 7), np.linspace(0, region.height, 5)), -1)
    pixels = np.vstack([grid.reshape(-1, 2), rng.uniform((0, 0), (region.width, region.height), (40, 2))])
    origins, directions = region_to_ray(
        pixels[:, 0],
        pixels[:, 1],
        *view_args(region, region_3d),
        is_camera_view=region_3d.view_perspective == "CAMERA",
    )
    for pixel, origin, direction in zip(pixels, origins, directions):
        expected_origin = np.array(view3d_utils.region_2d_to_origin_3d(region, region_3d, pixel))
        expected_direction = np.array(view3d_utils.region_2d_to_vector_3d(region, region_3d, pixel))
        scale = 1.0 + np.abs(expected_origin).max()
        np.testing.assert_allclose(origin, expected_origin, atol=2e-5 * scale)
        np.testing.assert_allclose(direction, expected_direction, atol=DIRECTION_TOLERANCE)


def test_plane_contains_location_3d_of_both_stroke_ends(view):
    region, region_3d = view
    rng = np.random.default_rng(1)
    depths = [(0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (3.0, -2.0, 4.0), (-6.0, 5.0, -1.0)]
    for _ in range(10):
        start, end = rng.uniform((0, 0), (region.width, region.height), (2, 2))
        plane = stroke_plane(start, end, *view_args(region, region_3d))
        for depth in depths:
            for pixel in (start, end):
                location = np.array(view3d_utils.region_2d_to_location_3d(region, region_3d, pixel, depth))
                origin = np.array(view3d_utils.region_2d_to_origin_3d(region, region_3d, pixel))
                reach = 1.0 + np.linalg.norm(location - origin)
                assert abs(plane.signed_distance(location)) < DIRECTION_TOLERANCE * reach


def test_plane_point_is_the_stroke_start_at_the_given_depth(view):
    region, region_3d = view
    start, end = (300.0, 200.0), (1200.0, 700.0)
    depth = (1.0, 2.0, 0.5)
    plane = stroke_plane(start, end, *view_args(region, region_3d), depth_point=depth)
    expected = np.array(view3d_utils.region_2d_to_location_3d(region, region_3d, start, depth))
    origin = np.array(view3d_utils.region_2d_to_origin_3d(region, region_3d, start))
    reach = 1.0 + np.linalg.norm(expected - origin)
    np.testing.assert_allclose(plane.point, expected, atol=DIRECTION_TOLERANCE * reach)
    pixel = view3d_utils.location_3d_to_region_2d(region, region_3d, plane.point)
    np.testing.assert_allclose(np.array(pixel), start, atol=0.1)


@pytest.fixture
def cube_row(startup):
    """Seven 0.8 cubes 3 apart on a line through the origin, across the viewport's view.

    The line runs along the screen's horizontal, so that view rays through
    the gaps between cubes stay in the gaps all through the row's depth.
    Yields (cubes, point along the row at a distance); removed afterwards.
    """
    for obj in list(bpy.data.objects):
        if obj.type == "MESH":
            bpy.data.objects.remove(obj)
    screen_right = np.linalg.inv(np.array(startup.region_3d.view_matrix))[:3, 0]
    axis = np.array([screen_right[0], screen_right[1], 0.0]) / np.hypot(*screen_right[:2])
    cubes = []
    for k in range(7):
        bpy.ops.mesh.primitive_cube_add(size=0.8, location=tuple(3.0 * (k - 3) * axis))
        cubes.append(bpy.context.active_object)
    cubes[2].rotation_euler = (0.3, 0.5, 0.2)  # a turned one: bound_box is local
    bpy.context.view_layer.update()
    yield cubes, lambda distance: tuple(distance * axis)
    for cube in cubes:
        bpy.data.objects.remove(cube)


def hit_objects(wedge, objects):
    """(candidate names, confirmed names), read from Blender as the modal will."""
    local_boxes = np.array([[tuple(corner) for corner in obj.bound_box] for obj in objects])
    matrices = np.array([np.array(obj.matrix_world) for obj in objects])
    candidates = candidate_mask(wedge, world_bound_boxes(local_boxes, matrices))
    confirmed = set()
    for obj, matrix in zip(objects, matrices):
        mesh = obj.data
        positions = np.empty(3 * len(mesh.vertices), dtype=np.float32)
        mesh.vertices.foreach_get("co", positions)
        corner_verts = np.empty(len(mesh.loops), dtype=np.int32)
        mesh.loops.foreach_get("vertex_index", corner_verts)
        loop_starts = np.empty(len(mesh.polygons), dtype=np.int32)
        mesh.polygons.foreach_get("loop_start", loop_starts)
        face_offsets = np.append(loop_starts, len(corner_verts))
        if confirm_hit(wedge, positions.reshape(-1, 3), corner_verts, face_offsets, matrix_world=matrix):
            confirmed.add(obj.name)
    return {obj.name for obj, hit in zip(objects, candidates) if hit}, confirmed


def pixel_of(region, region_3d, point):
    return np.array(view3d_utils.location_3d_to_region_2d(region, region_3d, point))


def test_a_stroke_along_the_row_hits_only_the_cubes_between_its_ends(view, cube_row):
    region, region_3d = view
    cube_row, along_row = cube_row
    # From the gap between cubes 0 and 1 to the gap between 4 and 5: the
    # plane contains the whole row's axis, the stroke only cubes 1-4.
    start, end = pixel_of(region, region_3d, along_row(-7.5)), pixel_of(region, region_3d, along_row(4.5))
    wedge = stroke_wedge(start, end, *view_args(region, region_3d))
    for cube in cube_row:
        corners = np.array(cube.matrix_world) @ np.column_stack([[tuple(c) for c in cube.bound_box], np.ones(8)]).T
        assert np.ptp(np.sign(wedge.plane.signed_distance(corners[:3].T))) == 2
    expected = {cube.name for cube in cube_row[1:5]}
    assert hit_objects(wedge, cube_row) == (expected, expected)


def test_a_stroke_across_one_cube_hits_only_it(view, cube_row):
    region, region_3d = view
    cube_row, _ = cube_row
    target = cube_row[2]
    centre = pixel_of(region, region_3d, target.matrix_world.translation)
    wedge = stroke_wedge(centre - (5.0, 60.0), centre + (5.0, 60.0), *view_args(region, region_3d))
    assert hit_objects(wedge, cube_row) == ({target.name}, {target.name})


def test_objects_behind_the_viewport_eye_are_not_hit(startup, cube_row):
    region, region_3d = startup.region, startup.region_3d
    cube_row, along_row = cube_row
    start, end = pixel_of(region, region_3d, along_row(-7.5)), pixel_of(region, region_3d, along_row(4.5))
    wedge = stroke_wedge(start, end, *view_args(region, region_3d))
    # Mirror a hit cube through the eye: on the plane, but behind the view.
    eye = np.linalg.inv(np.array(region_3d.view_matrix))[:3, 3]
    behind = cube_row[3]
    behind.location = tuple(2.0 * eye - np.array(cube_row[3].location))
    bpy.context.view_layer.update()
    world = np.array(behind.matrix_world)
    corners = world[:3, :3] @ np.array([tuple(c) for c in behind.bound_box]).T + world[:3, 3:]
    assert np.ptp(np.sign(wedge.plane.signed_distance(corners.T))) == 2
    expected = {cube.name for cube in cube_row[1:5]} - {behind.name}
    assert hit_objects(wedge, cube_row) == (expected, expected)
