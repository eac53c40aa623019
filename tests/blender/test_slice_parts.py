"""One piece per part: what falls apart in a cut becomes pieces of their own, with their own bodies."""

import bmesh
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from mathutils import Vector  # noqa: E402

import blade_slice  # noqa: E402
from blade_slice.core.mesh.mass import mass_properties, volume_and_center  # noqa: E402
from blade_slice.core.mesh.parts import split_parts  # noqa: E402
from blade_slice.cut.shatter import shatter_object  # noqa: E402
from blade_slice.mesh.mesh_io import read_mesh  # noqa: E402
from blade_slice.physics import rigid_bodies  # noqa: E402

pytestmark = pytest.mark.usefixtures("registered_addon")


def boxes_object(scene, boxes, name="Shape"):
    """One mesh object made of axis-aligned boxes (min corner, max corner), joined where they touch."""
    bm = bmesh.new()
    for low, high in boxes:
        centre = (np.add(low, high) / 2).tolist()
        size = np.subtract(high, low)
        geometry = bmesh.ops.create_cube(bm, size=1.0)
        bmesh.ops.scale(bm, vec=size.tolist(), verts=geometry["verts"])
        bmesh.ops.translate(bm, vec=centre, verts=geometry["verts"])
    bmesh.ops.remove_doubles(bm, verts=bm.verts, dist=1e-6)
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return obj


def u_shape(scene):
    """A U: a base 3 x 1 x 1 and two arms 1 x 1 x 2 standing on its ends (volume 7)."""
    return boxes_object(
        scene,
        [((-1.5, -0.5, 0), (1.5, 0.5, 1)), ((-1.5, -0.5, 1), (-0.5, 0.5, 3)), ((0.5, -0.5, 1), (1.5, 0.5, 3))],
        "U",
    )


def world_volume_and_centre(obj):
    data, _ = read_mesh(obj)
    volume, centre = volume_and_center(data)
    return volume * abs(np.linalg.det(np.array(obj.matrix_world)[:3, :3])), np.array(obj.matrix_world) @ [*centre, 1]


def test_a_u_cut_across_both_arms_gives_three_pieces(scene):
    shape = u_shape(scene)
    pieces = blade_slice.slice_object(shape, (0, 0, 2), (0, 0, 1), physics=False)
    assert (len(pieces.upper), len(pieces.lower)) == (2, 1)
    volumes = sorted(world_volume_and_centre(piece)[0] for piece in pieces)
    assert volumes == pytest.approx([1.0, 1.0, 5.0])
    for piece in pieces:  # each origin at its own centre of mass
        _, centre = world_volume_and_centre(piece)
        assert centre[:3] == pytest.approx(np.array(piece.matrix_world.translation), abs=1e-6)
        assert piece.data.validate(verbose=True) is False


def test_three_cubes_in_one_mesh_give_three_pieces_a_side(scene):
    cubes = boxes_object(scene, [((3 * k, 0, 0), (3 * k + 1, 1, 1)) for k in range(3)], "Cubes")
    pieces = blade_slice.slice_object(cubes, (0, 0, 0.3), (0, 0, 1), physics=False)
    assert (len(pieces.upper), len(pieces.lower)) == (3, 3)
    assert sum(world_volume_and_centre(piece)[0] for piece in pieces) == pytest.approx(3.0)


def world_box(obj):
    corners = np.array([obj.matrix_world @ Vector(corner) for corner in obj.bound_box])
    return corners.min(axis=0), corners.max(axis=0)


def test_suzannes_eyes_stay_with_her_head_and_no_two_pieces_start_inside_one_another(scene):
    bpy.ops.mesh.primitive_monkey_add()
    suzanne = bpy.context.active_object
    pieces = blade_slice.slice_object(suzanne, (0, 0, 0.25), (0, 0, 1), physics=False)  # through the eyes
    for side in (pieces.upper, pieces.lower):
        boxes = [world_box(piece) for piece in side]
        for k, (lo, hi) in enumerate(boxes):
            for other_lo, other_hi in boxes[k + 1 :]:
                shared = np.clip(np.minimum(hi, other_hi) - np.maximum(lo, other_lo), 0, None)
                smaller = np.minimum(hi - lo, other_hi - other_lo)
                assert (shared / smaller).prod() < 0.5
    upper_faces = sum(len(piece.data.polygons) for piece in pieces.upper)
    assert max(len(piece.data.polygons) for piece in pieces.upper) > 0.9 * upper_faces  # the eyes went along


def test_parts_can_stay_one_piece(scene):
    shape = u_shape(scene)
    pieces = blade_slice.slice_object(shape, (0, 0, 2), (0, 0, 1), physics=False, separate_parts=False)
    assert len(pieces) == 2


def test_the_arm_tips_fly_apart_as_bodies_of_their_own(scene):
    world = rigid_bodies.ensure_rigid_body_world(scene)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, -0.5))
    ground = bpy.context.object
    ground.scale = (20, 20, 1)
    world.collection.objects.link(ground)
    ground.rigid_body.type = "PASSIVE"
    shape = u_shape(scene)
    scene.frame_set(1)
    pieces = blade_slice.slice_object(shape, (0, 0, 2), (0.4, 0, 1), separation_speed=2.0)
    tips = pieces.upper
    assert len(tips) == 2 and all(tip.rigid_body is not None for tip in tips)
    for tip in tips:  # each its own body, its hull about its own arm (the gap between them is 1 wide)
        assert tip.dimensions.x < 1.01
    assert sum(tip.rigid_body.mass for tip in tips) == pytest.approx(2000.0, rel=1e-3)  # 2 m^3 at 1000 kg/m^3
    start = (tips[0].matrix_world.translation - tips[1].matrix_world.translation).length
    for frame in range(2, 26):
        scene.frame_set(frame)
    end = (tips[0].matrix_world.translation - tips[1].matrix_world.translation).length
    assert abs(end - start) > 1e-3  # not welded in mid-air (one body kept them exactly apart): each falls on its own


def test_shatter_counts_parts_as_pieces(scene):
    shape = u_shape(scene)
    pieces = shatter_object(shape, 6, seed=2, physics=False)
    assert len(pieces) >= 6
    for piece in pieces:
        data, _ = read_mesh(piece)

        assert len(split_parts(data)) == 1, piece.name
    assert sum(world_volume_and_centre(piece)[0] for piece in pieces) == pytest.approx(7.0)


def test_suzannes_float32_pieces_have_the_float64_volume_and_centre_up_to_float32_rounding(scene):
    """Blender's float32 positions are summed from float32 products (`volume_and_center`): each piece of an
    open, subdivided Suzanne cut through her eyes (her halves in parts) has the float64 tetrahedra's volume and
    centre (`mass_properties`, about the same point) to float32 rounding, and its origin at that centre."""
    bpy.ops.mesh.primitive_monkey_add()
    suzanne = bpy.context.active_object
    suzanne.modifiers.new("Subdivision", "SUBSURF").levels = 2
    pieces = blade_slice.slice_object(suzanne, (0.0, 0.0, 0.25), (0.3, -0.2, 1.0), physics=False)
    assert len(pieces) >= 2
    for piece in pieces:
        data, _ = read_mesh(piece)
        assert data.positions.dtype == np.float32
        volume, centre = volume_and_center(data)
        exact = mass_properties(data)
        size = float(np.ptp(data.positions, axis=0).max())
        assert volume == pytest.approx(exact.volume, rel=1e-6, abs=1e-6 * size**3)
        np.testing.assert_allclose(centre, exact.center_of_mass, atol=1e-6 * size)
        np.testing.assert_allclose(centre, 0.0, atol=1e-6 * size)  # recentred: its origin is its centre
