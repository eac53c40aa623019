"""What the Blender side passes to the caps: which UV maps get the projection, what is said of open meshes."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import blade_slice  # noqa: E402
from blade_slice.cut.slicing import SliceOptions  # noqa: E402
from blade_slice.ui.operators import cut_objects  # noqa: E402

pytestmark = pytest.mark.usefixtures("registered_addon")


def cube_with_lightmap(add_primitive):
    """A cube whose first UV map is for textures and whose second is a lightmap (islands packed apart)."""
    cube = add_primitive("cube")
    lightmap = cube.data.uv_layers.new(name="Lightmap")
    cube.data.uv_layers.active = lightmap
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.uv.lightmap_pack()
    bpy.ops.object.mode_set(mode="OBJECT")
    cube.data.uv_layers["UVMap"].active_render = True
    return cube


def cap_uv_areas(piece, uv_map):
    """UV area of each cap face (faces with the cap material) in `uv_map`."""
    mesh = piece.data
    cap_slot = next(i for i, slot in enumerate(piece.material_slots) if slot.material and "Cap" in slot.material.name)
    uv = np.array([tuple(mesh.uv_layers[uv_map].uv[i].vector) for i in range(len(mesh.loops))])
    areas = []
    for face in mesh.polygons:
        if face.material_index == cap_slot:
            points = uv[list(face.loop_indices)]
            x, y = points[:, 0], points[:, 1]
            areas.append(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    return areas


@pytest.mark.parametrize("choice, projected", [("RENDER", {"UVMap"}), ("ALL", {"UVMap", "Lightmap"})])
def test_only_the_render_uv_map_gets_the_cap_projection_by_default(add_primitive, choice, projected):
    cube = cube_with_lightmap(add_primitive)
    pieces = blade_slice.slice_object(cube, (0.0, 0.0, 0.2), (0.1, 0.0, 1.0), physics=False, cap_uv_maps=choice)
    for piece in pieces:
        for uv_map in ("UVMap", "Lightmap"):
            areas = cap_uv_areas(piece, uv_map)
            assert areas, piece.name
            if uv_map in projected:
                assert min(areas) > 1e-3, (uv_map, areas)
            else:  # a point: it covers none of the lightmap's packed islands
                assert max(areas) < 1e-12, (uv_map, areas)


def test_named_uv_maps_are_checked(add_primitive):
    cube = cube_with_lightmap(add_primitive)
    with pytest.raises(blade_slice.SliceError, match="Nonexistent"):
        blade_slice.slice_object(cube, (0.0, 0.0, 0.2), (0.0, 0.0, 1.0), physics=False, cap_uv_maps=("Nonexistent",))
    assert cube.name in bpy.data.objects


def test_an_open_mesh_is_cut_and_its_open_outlines_are_reported(link_object):
    corners = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4)]  # a box open on its top
    mesh = bpy.data.meshes.new("Cube")
    mesh.from_pydata(corners, [], faces)
    cube = link_object(mesh, "Cube")
    reports = []
    # across the open top: the outline on each half is a U, which closes into no loop
    made = cut_objects(
        bpy.context,
        [cube],
        (0.1, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        SliceOptions(physics=False),
        lambda kinds, message: reports.append((kinds, message)),
    )
    assert len(made) == 2
    assert ({"WARNING"}, "Cube: 1 open outline left uncapped (the mesh is open along the cut)") in reports
