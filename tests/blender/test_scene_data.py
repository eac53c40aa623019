"""Nothing of the artist's is lost in a cut, and what must not be cut is not.

Fragments keep the source's custom properties, pass index, colour, visibility and
render settings, constraints, shape keys (cut like positions) and, when the cut
reads the base mesh, its modifier stack; children follow the fragment that holds
their origin; Geometry Nodes instances are realized and cut; lineage ids are never
reused. Objects and collections marked uncuttable, and by default passive rigid
bodies in blade mode, are left alone. Physics stays off unless a test says
otherwise; the two physics tests at the end are the lead's (marked).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from mathutils import Matrix  # noqa: E402

import blade_slice  # noqa: E402
from blade_slice import compat  # noqa: E402
from blade_slice.core.mesh.mass import mass_properties  # noqa: E402
from blade_slice.core.view.view_plane import stroke_wedge, world_to_region  # noqa: E402
from blade_slice.cut import fragments  # noqa: E402
from blade_slice.cut.shatter import shatter_object  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402
from blade_slice.ui import (  # noqa: E402
    blade_mode,
    operators,
    panels,  # noqa: E402
    preferences,
)

VOLUME_TOLERANCE = 1e-5  # relative: positions are float32
POSITION_TOLERANCE = 2e-5
PLANE = ((0.0, 0.0, 0.1), (0.0, 0.0, 1.0))


pytestmark = pytest.mark.usefixtures("registered_addon")


def cut(obj, plane=PLANE, **options):
    options.setdefault("physics", False)
    pieces = blade_slice.slice_object(obj, *plane, **options)
    assert pieces is not None
    return pieces


def shown_volume(obj) -> float:
    """World volume of the mesh as shown (modifiers, shape keys)."""
    data, _ = mesh_io.read_mesh(obj)
    return mass_properties(data).volume * abs(obj.matrix_world.determinant())


def shown_world_positions(obj) -> np.ndarray:
    data, _ = mesh_io.read_mesh(obj)
    matrix = np.array(obj.matrix_world)
    return data.positions @ matrix[:3, :3].T + matrix[:3, 3]


def datablocks() -> dict[str, set[str]]:
    return {kind: set(getattr(bpy.data, kind).keys()) for kind in ("objects", "meshes", "node_groups", "shape_keys")}


# -- object settings -------------------------------------------------------------


def test_fragments_keep_custom_properties_settings_and_constraints(add_primitive):
    obj = add_primitive("cube")
    obj["hp"] = 40
    obj.id_properties_ui("hp").update(min=0, max=100, description="Hit points")
    obj["game_tag"] = "crate"
    obj["drops"] = {"coins": 3, "odds": [0.5, 0.25]}
    obj["offset"] = [1.0, 2.0, 3.0]
    obj.data["surface"] = "wood"
    obj.pass_index = 7
    obj.color = (0.2, 0.4, 0.6, 1.0)
    obj.visible_shadow = False
    obj.visible_glossy = False
    obj.hide_select = True
    obj.is_holdout = True
    obj.display_type = "WIRE"
    obj.show_in_front = True
    obj.cycles.use_motion_blur = False  # a property group an add-on registers
    obj.cycles.motion_steps = 3
    limit = obj.constraints.new("LIMIT_LOCATION")
    limit.use_min_z, limit.min_z = True, -4.0
    obj.constraints.new("TRACK_TO").target = add_primitive("uv_sphere", location=(0.0, 5.0, 0.0))
    obj = bpy.data.objects["Cube"]

    for piece in cut(obj):
        assert (piece["hp"], piece["game_tag"], piece["drops"].to_dict(), list(piece["offset"])) == (
            40,
            "crate",
            {"coins": 3, "odds": [0.5, 0.25]},
            [1.0, 2.0, 3.0],
        )
        ui_data = piece.id_properties_ui("hp").as_dict()
        assert (ui_data["min"], ui_data["max"], ui_data["description"]) == (0, 100, "Hit points")
        assert piece.data["surface"] == "wood"
        assert piece.pass_index == 7
        assert tuple(piece.color) == pytest.approx((0.2, 0.4, 0.6, 1.0))
        assert (piece.visible_shadow, piece.visible_glossy, piece.hide_select, piece.is_holdout) == (
            False,
            False,
            True,
            True,
        )
        assert (piece.display_type, piece.show_in_front) == ("WIRE", True)
        assert (piece.cycles.use_motion_blur, piece.cycles.motion_steps) == (False, 3)
        assert [c.type for c in piece.constraints] == ["LIMIT_LOCATION", "TRACK_TO"]
        assert piece.constraints[0].min_z == -4.0 and piece.constraints[0].use_min_z
        assert piece.constraints[1].target.name == "Sphere"


def test_the_cuts_of_one_stroke_each_give_their_fragments_their_own_sources_settings(add_primitive):
    """A stroke's cuts share what is registered on objects and meshes (found once), not the values: each
    fragment has its own source's registered and object settings."""
    plain = add_primitive("cube", location=(-2.0, 0.0, 0.0))
    tuned = add_primitive("cube", location=(2.0, 0.0, 0.0))
    tuned.cycles.use_motion_blur = False
    tuned.cycles.motion_steps = 3
    tuned.cycles.use_camera_cull = True
    tuned.pass_index = 5
    options = blade_slice.SliceOptions(physics=False)
    made = operators.cut_objects(bpy.context, [plain, tuned], *PLANE, options, lambda *_: None)
    assert len(made) == 4
    for piece in made:
        from_tuned = piece[fragments.SOURCE_KEY] == "Cube.001"
        settings = piece.cycles.motion_steps, piece.cycles.use_motion_blur, piece.cycles.use_camera_cull
        assert settings == ((3, False, True) if from_tuned else (1, True, False))
        assert piece.pass_index == (5 if from_tuned else 0)


def test_the_lineage_is_not_copied_as_a_custom_property(add_primitive):
    obj = add_primitive("cube")
    first, _ = cut(obj)
    first_name, first_id = first.name, first[fragments.ID_KEY]
    again, _ = cut(first, ((0.0, 0.3, 0.0), (0.0, 1.0, 0.0)))
    assert (again[fragments.SOURCE_KEY], again[fragments.SOURCE_ID_KEY]) == (first_name, first_id)
    assert (again[fragments.ROOT_KEY], again[fragments.CUTS_KEY]) == ("Cube", 2)
    assert again[fragments.ID_KEY] != first_id


def test_lineage_ids_are_unique_and_never_name_a_later_object(add_primitive):
    obj = add_primitive("cube")
    upper, lower = cut(obj)
    source_id = upper[fragments.SOURCE_ID_KEY]
    assert lower[fragments.SOURCE_ID_KEY] == source_id == upper[fragments.ROOT_ID_KEY]
    assert upper[fragments.ID_KEY] != lower[fragments.ID_KEY] != source_id
    # The source is gone; a new object takes its name, and the recorded name now points at it.
    newcomer = add_primitive("cube")
    assert newcomer.name == upper[fragments.SOURCE_KEY] == "Cube"
    assert fragments.find_by_lineage_id(source_id) is None
    assert fragments.find_by_lineage_id(upper[fragments.ID_KEY]) == upper
    upper_id = upper[fragments.ID_KEY]
    pieces = cut(upper, ((0.0, 0.0, 0.5), (0.0, 0.0, 1.0)))
    assert {piece[fragments.SOURCE_ID_KEY] for piece in pieces} == {upper_id}
    assert {piece[fragments.ROOT_ID_KEY] for piece in pieces} == {source_id}
    ids = [obj.get(fragments.ID_KEY) for obj in bpy.data.objects if fragments.ID_KEY in obj]
    assert len(ids) == len(set(ids))


def test_a_hidden_source_gives_hidden_fragments(add_primitive):
    obj = add_primitive("cube")
    obj.hide_set(True)
    obj.hide_render = True
    for piece in cut(obj):
        assert piece.hide_get() and piece.hide_render


# -- children --------------------------------------------------------------------


def test_children_keep_their_world_transform_and_follow_the_piece_holding_their_origin(add_primitive):
    obj = add_primitive("cube", location=(1.0, 0.0, 0.0))
    obj.rotation_euler = (0.3, 0.2, 0.1)
    obj.scale = (1.0, 2.0, 1.0)
    above = add_primitive("uv_sphere", radius=0.1, location=(1.0, 0.0, 0.6))
    below = add_primitive("uv_sphere", radius=0.1, location=(1.2, 0.1, -0.5))
    outside = add_primitive("uv_sphere", radius=0.1, location=(1.0, 0.0, 9.0))
    by_vertex = add_primitive("uv_sphere", radius=0.1, location=(1.0, 0.0, -0.8))
    for child in (above, below, outside):
        child.parent = obj
        child.matrix_parent_inverse = obj.matrix_world.inverted()
    by_vertex.parent = obj
    by_vertex.parent_type = "VERTEX"
    by_vertex.parent_vertices[0] = 0
    bpy.context.view_layer.update()
    children = (above, below, outside, by_vertex)
    worlds = [child.matrix_world.copy() for child in children]

    upper, lower = cut(obj, ((1.0, 0.0, 0.05), (0.0, 0.0, 1.0)))
    bpy.context.view_layer.update()
    assert [child.parent for child in children] == [upper, lower, upper, lower]
    assert by_vertex.parent_type == "OBJECT"
    for child, world in zip(children, worlds):
        np.testing.assert_allclose(np.array(child.matrix_world), np.array(world), atol=1e-5)
    upper.location.x += 2.0
    bpy.context.view_layer.update()
    np.testing.assert_allclose(
        np.array(above.matrix_world.translation), np.array(worlds[0].translation) + [2, 0, 0], atol=1e-5
    )
    np.testing.assert_allclose(np.array(below.matrix_world), np.array(worlds[1]), atol=1e-5)


def test_children_of_a_kept_source_move_to_the_pieces_too(add_primitive):
    obj = add_primitive("cube")
    child = add_primitive("uv_sphere", radius=0.1, location=(0.0, 0.0, -0.5))
    child.parent = obj
    upper, lower = cut(obj, keep_source=True)
    assert child.parent == lower and obj.name in bpy.data.objects


# -- shape keys ------------------------------------------------------------------


def shape_keyed_cube(add_primitive):
    """A cube with a Basis, a Tall key (z doubled, half on, limited to a group), a muted Wide key relative to Tall."""
    obj = add_primitive("cube")
    base = np.array([vertex.co for vertex in obj.data.vertices], np.float32)
    top = obj.vertex_groups.new(name="Top")
    top.add([i for i, co in enumerate(base) if co[2] > 0], 1.0, "REPLACE")
    obj.shape_key_add(name="Basis")
    tall = obj.shape_key_add(name="Tall")
    tall.data.foreach_set("co", (base * [1.0, 1.0, 2.0]).astype(np.float32).ravel())
    tall.slider_max = 2.0
    tall.value = 0.5
    wide = obj.shape_key_add(name="Wide")
    wide.data.foreach_set("co", (base * [3.0, 1.0, 2.0]).astype(np.float32).ravel())
    wide.relative_key = tall
    wide.vertex_group = "Top"
    wide.mute = True
    wide.value = 0.7
    obj.data.shape_keys.key_blocks["Basis"].interpolation = "KEY_CARDINAL"
    return obj


def set_key(objects, name, value):
    for obj in objects:
        obj.data.shape_keys.key_blocks[name].value = value
    bpy.context.view_layer.update()


@pytest.mark.parametrize("use_evaluated", [True, False])
def test_shape_keys_are_cut_like_positions(add_primitive, use_evaluated):
    obj = shape_keyed_cube(add_primitive)
    settings = {
        (b.name, b.relative_key.name, b.value, b.slider_min, b.slider_max, b.vertex_group, b.mute, b.interpolation)
        for b in obj.data.shape_keys.key_blocks
    }
    volumes = {}
    for tall in (0.0, 0.5, 2.0):
        set_key([obj], "Tall", tall)
        volumes[tall] = shown_volume(obj)
    set_key([obj], "Tall", 0.5)
    pieces = cut(obj, ((0.0, 0.0, 0.35), (0.0, 0.0, 1.0)), use_evaluated=use_evaluated)
    for piece in pieces:
        keys = piece.data.shape_keys
        assert [b.name for b in keys.key_blocks] == ["Basis", "Tall", "Wide"]
        assert {
            (b.name, b.relative_key.name, b.value, b.slider_min, b.slider_max, b.vertex_group, b.mute, b.interpolation)
            for b in keys.key_blocks
        } == settings
        assert piece.data.validate(verbose=True) is False
    # The cap follows every key: the pieces stay closed and together hold the source's volume at any mix.
    for tall in (0.0, 0.5, 2.0):
        set_key(pieces, "Tall", tall)
        assert sum(shown_volume(piece) for piece in pieces) == pytest.approx(volumes[tall], rel=VOLUME_TOLERANCE)


def test_shatter_pieces_keep_the_shape_keys_and_custom_properties(add_primitive):
    obj = shape_keyed_cube(add_primitive)
    obj["hp"] = 3
    volumes = {}
    for tall in (0.0, 2.0):
        set_key([obj], "Tall", tall)
        volumes[tall] = shown_volume(obj)
    pieces = shatter_object(obj, 5, seed=3, physics=False)
    assert len(pieces) == 5 and all(piece["hp"] == 3 for piece in pieces)
    for tall in (0.0, 2.0):
        set_key(pieces, "Tall", tall)
        assert sum(shown_volume(piece) for piece in pieces) == pytest.approx(volumes[tall], rel=VOLUME_TOLERANCE)


def test_children_of_a_shattered_source_follow_a_piece(add_primitive):
    obj = add_primitive("cube")
    child = add_primitive("uv_sphere", radius=0.1, location=(0.3, 0.3, 0.3))
    child.parent = obj
    bpy.context.view_layer.update()
    world = child.matrix_world.copy()
    pieces = shatter_object(obj, 4, seed=1, physics=False)
    assert child.parent in pieces
    np.testing.assert_allclose(np.array(child.matrix_world), np.array(world), atol=1e-5)


def test_a_shape_key_cut_as_shown_keeps_what_was_shown(add_primitive):
    obj = shape_keyed_cube(add_primitive)
    shown = shown_world_positions(obj)
    plane = ((0.0, 0.0, 0.35), (0.0, 0.0, 1.0))
    pieces = cut(obj, plane)
    for piece in pieces:
        positions = shown_world_positions(piece)
        # Every piece vertex is a vertex of the source as shown or lies on the cut.
        on_plane = np.abs(positions[:, 2] - 0.35) < POSITION_TOLERANCE
        nearest = np.sqrt(((positions[:, None] - shown[None]) ** 2).sum(axis=2)).min(axis=1)
        assert np.all(on_plane | (nearest < POSITION_TOLERANCE))


def test_shape_keys_under_applied_modifiers_are_baked_in(add_primitive):
    obj = shape_keyed_cube(add_primitive)
    obj.modifiers.new("Bevel", "BEVEL")
    volume = shown_volume(obj)
    pieces = cut(obj)
    assert all(piece.data.shape_keys is None for piece in pieces)
    assert sum(shown_volume(piece) for piece in pieces) == pytest.approx(volume, rel=VOLUME_TOLERANCE)


def test_shape_key_animation_and_drivers_are_kept(add_primitive):
    obj = shape_keyed_cube(add_primitive)
    tall = obj.data.shape_keys.key_blocks["Tall"]
    tall.keyframe_insert("value", frame=1)
    tall.value = 1.5
    tall.keyframe_insert("value", frame=10)
    driver = obj.data.shape_keys.key_blocks["Wide"].driver_add("value").driver
    driver.expression = "0.25"
    pieces = cut(obj)
    scene = bpy.context.scene
    for frame, value in ((1, 0.5), (10, 1.5)):
        scene.frame_set(frame)
        for piece in pieces:
            assert piece.data.shape_keys.key_blocks["Tall"].value == pytest.approx(value)
            assert piece.data.shape_keys.key_blocks["Wide"].value == pytest.approx(0.25)


# -- modifiers -------------------------------------------------------------------


def test_without_use_modifiers_the_cage_is_cut_and_the_stack_kept(add_primitive):
    obj = add_primitive("cube")
    obj.data.transform(Matrix.Translation((2.0, 0.0, 0.0)))  # the cage beside its mirror plane
    mirror = obj.modifiers.new("Mirror", "MIRROR")
    mirror.use_axis = (True, False, False)
    array = obj.modifiers.new("Array", "ARRAY")
    array.count = 3
    array.relative_offset_displace = (0.0, 1.0, 0.0)
    subdivision = obj.modifiers.new("Subdivision", "SUBSURF")
    subdivision.levels, subdivision.show_viewport = 2, False  # a render-only subdivision
    volume = shown_volume(obj)
    assert volume == pytest.approx(2 * 3 * 8.0, rel=VOLUME_TOLERANCE)
    matrix = obj.matrix_world.copy()

    pieces = cut(obj, ((0.0, 0.0, 0.1), (0.0, 0.3, 1.0)), use_evaluated=False)
    for piece in pieces:
        assert [(m.name, m.type) for m in piece.modifiers] == [
            ("Mirror", "MIRROR"),
            ("Array", "ARRAY"),
            ("Subdivision", "SUBSURF"),
        ]
        assert tuple(piece.modifiers["Mirror"].use_axis) == (True, False, False)
        assert piece.modifiers["Array"].count == 3
        assert (piece.modifiers["Subdivision"].levels, piece.modifiers["Subdivision"].show_viewport) == (2, False)
        assert piece.matrix_world == matrix  # Mirror and Array work about the source's origin
    assert sum(shown_volume(piece) for piece in pieces) == pytest.approx(volume, rel=VOLUME_TOLERANCE)


def test_a_skinned_prop_cut_without_use_modifiers_keeps_deforming_with_its_armature(add_primitive, link_object):
    armature = link_object(bpy.data.armatures.new("Rig"), "Rig")
    bpy.ops.object.mode_set(mode="EDIT")
    bone = armature.data.edit_bones.new("Bone")
    bone.head, bone.tail = (0.0, 0.0, -1.0), (0.0, 0.0, 1.0)
    bpy.ops.object.mode_set(mode="OBJECT")
    prop = add_primitive("cube")
    prop.vertex_groups.new(name="Bone").add(range(8), 1.0, "REPLACE")
    prop.modifiers.new("Armature", "ARMATURE").object = armature
    prop.parent = armature
    pieces = cut(prop, use_evaluated=False)
    rest = [shown_world_positions(piece) for piece in pieces]
    pose = Matrix.Translation((0.5, 0.0, 0.0)) @ Matrix.Rotation(math.radians(30.0), 4, "Y")
    armature.pose.bones["Bone"].matrix_basis = pose
    bpy.context.view_layer.update()
    bone_rest = np.array(armature.data.bones["Bone"].matrix_local)
    deform = bone_rest @ np.array(pose) @ np.linalg.inv(bone_rest)
    for piece, positions in zip(pieces, rest):
        assert piece.modifiers["Armature"].object == armature and piece.parent == armature
        expected = positions @ deform[:3, :3].T + deform[:3, 3]
        np.testing.assert_allclose(shown_world_positions(piece), expected, atol=POSITION_TOLERANCE)


def test_with_use_modifiers_the_stack_is_applied_and_not_kept(add_primitive):
    obj = add_primitive("cube")
    obj.modifiers.new("Array", "ARRAY").count = 3
    volume = shown_volume(obj)
    pieces = cut(obj)
    assert all(len(piece.modifiers) == 0 for piece in pieces)
    assert sum(shown_volume(piece) for piece in pieces) == pytest.approx(volume, rel=VOLUME_TOLERANCE)


# -- Geometry Nodes instances ---------------------------------------------------


def instancing_grid(add_primitive):
    """A grid whose Geometry Nodes put a cube of size 0.5 on each of its points (and show no faces of its own)."""
    grid = add_primitive("grid", x_subdivisions=2, y_subdivisions=2, size=4.0)
    tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    instance = tree.nodes.new("GeometryNodeInstanceOnPoints")
    cube = tree.nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (0.5, 0.5, 0.5)
    tree.links.new(tree.nodes.new("NodeGroupInput").outputs[0], instance.inputs["Points"])
    tree.links.new(cube.outputs["Mesh"], instance.inputs["Instance"])
    tree.links.new(instance.outputs["Instances"], tree.nodes.new("NodeGroupOutput").inputs[0])
    grid.modifiers.new("Scatter", "NODES").node_group = tree
    return grid


def test_geometry_nodes_instances_are_realized_and_cut(add_primitive):
    grid = instancing_grid(add_primitive)
    before = datablocks()
    cubes = len(grid.data.vertices)
    pieces = cut(grid, ((0.0, 0.0, 0.1), (0.0, 0.0, 1.0)))
    assert sum(shown_volume(piece) for piece in pieces) == pytest.approx(cubes * 0.125, rel=VOLUME_TOLERANCE)
    assert len(pieces.upper) == len(pieces.lower) == cubes  # every instance is a part, so a piece of its own
    assert all(len(piece.data.polygons) == 6 for piece in pieces)
    after = datablocks()
    assert after["node_groups"] == before["node_groups"]


def test_reading_instances_leaves_the_source_as_it_was(add_primitive):
    grid = instancing_grid(add_primitive)
    before = datablocks()
    assert blade_slice.slice_object(grid, (0.0, 0.0, 5.0), (0.0, 0.0, 1.0), physics=False) is None
    assert datablocks() == before
    assert [m.name for m in grid.modifiers] == ["Scatter"]
    pieces = cut(grid, keep_source=True)
    assert [m.name for m in grid.modifiers] == ["Scatter"] and len(pieces) == 2 * len(grid.data.vertices)


# -- protection ------------------------------------------------------------------


def test_an_uncuttable_object_is_refused_by_slice_and_shatter(add_primitive):
    obj = add_primitive("cube")
    obj.blade_uncuttable = True
    before = datablocks()
    with pytest.raises(blade_slice.SliceError, match="Cube is marked uncuttable"):
        blade_slice.slice_object(obj, *PLANE, physics=False)
    with pytest.raises(blade_slice.SliceError, match="uncuttable"):
        shatter_object(obj, 4, physics=False)
    assert datablocks() == before


def test_the_shatter_operator_refuses_an_uncuttable_object(add_primitive):
    obj = add_primitive("cube")
    obj.blade_uncuttable = True
    before = datablocks()
    with pytest.raises(RuntimeError, match="Cube is marked uncuttable"):  # an operator's error, seen from Python
        bpy.ops.blade.shatter(pieces=4, physics=False)
    assert datablocks() == before


def test_the_slice_operator_skips_uncuttable_objects_and_says_why(add_primitive):
    safe = add_primitive("cube", location=(0.0, 0.0, 0.0))
    safe.name = "Hero"
    safe.blade_uncuttable = True
    add_primitive("cube", location=(3.0, 0.0, 0.0)).name = "Crate"
    for obj in bpy.context.scene.objects:
        obj.select_set(True)
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.1), plane_no=(0.0, 0.0, 1.0), physics=False) == {"FINISHED"}
    assert "Hero" in bpy.data.objects and "Crate" not in bpy.data.objects
    assert {obj[fragments.SOURCE_KEY] for obj in bpy.data.objects if fragments.SOURCE_KEY in obj} == {"Crate"}


def test_a_collection_marked_uncuttable_protects_everything_inside_it(add_primitive, scene):
    environment = bpy.data.collections.new("Environment")
    scene.collection.children.link(environment)
    walls = bpy.data.collections.new("Walls")
    environment.children.link(walls)
    obj = add_primitive("cube")
    scene.collection.objects.unlink(obj)
    walls.objects.link(obj)
    assert fragments.uncuttable_reason(obj) is None
    environment.blade_uncuttable = True
    with pytest.raises(blade_slice.SliceError, match="collection Environment, which is marked uncuttable"):
        blade_slice.slice_object(obj, *PLANE, physics=False)


def test_the_sidebar_shows_the_marks_of_the_active_object_and_collection(add_primitive, scene):
    obj = add_primitive("cube")
    collection = bpy.data.collections.new("Props")
    scene.collection.children.link(collection)
    layout = RecordingLayout()
    context = SimpleNamespace(object=obj, collection=collection, scene=scene, preferences=bpy.context.preferences)
    panels.VIEW3D_PT_blade_protection.draw(SimpleNamespace(layout=layout), context)
    assert [(item[1], item[2]) for item in layout.items if item[0] == "prop"] == [
        (obj, fragments.UNCUTTABLE_PROPERTY),
        (collection, fragments.UNCUTTABLE_PROPERTY),
    ]
    collection.objects.link(obj)
    collection.blade_uncuttable = True
    layout = RecordingLayout()
    panels.VIEW3D_PT_blade_protection.draw(SimpleNamespace(layout=layout), context)
    assert any(item[0] == "label" and "Props" in item[1] for item in layout.items)


class RecordingLayout:
    """What a panel draws: ("prop", data, name) and ("label", text) items."""

    def __init__(self):
        self.items = []

    def prop(self, data, name, **options):
        self.items.append(("prop", data, name))

    def label(self, text="", **options):
        self.items.append(("label", text))


def stroke_across(view3d, points):
    """The blade wedge of a stroke through the view from the first to the last point (world)."""
    region, region_3d = view3d.region, view3d.region_3d
    perspective = np.array(region_3d.perspective_matrix)
    pixels = [world_to_region(np.asarray(p, np.float64), region.width, region.height, perspective) for p in points]
    return stroke_wedge(
        pixels[0],
        pixels[-1],
        region.width,
        region.height,
        perspective,
        region_3d.is_perspective,
        np.array(region_3d.view_matrix),
        depth_point=tuple(region_3d.view_location),
    )


def add_cube(name, location, size=0.5):
    cube = add_mesh_primitive("cube", size=size, location=tuple(location))
    cube.name = name
    return cube


def test_blade_mode_passes_over_passive_bodies_and_uncuttable_objects(view3d, monkeypatch):
    focus = np.array(view3d.region_3d.view_location)
    right = np.linalg.inv(np.array(view3d.region_3d.view_matrix))[:3, 0]
    names = ["Ground", "Hero", "Crate", "Barrel"]
    objects = [add_cube(name, focus + (k - 1.5) * right) for k, name in enumerate(names)]
    bpy.ops.rigidbody.world_add()
    with bpy.context.temp_override(object=objects[0], active_object=objects[0], selected_objects=[objects[0]]):
        bpy.ops.rigidbody.object_add(type="PASSIVE")
    with bpy.context.temp_override(object=objects[3], active_object=objects[3], selected_objects=[objects[3]]):
        bpy.ops.rigidbody.object_add(type="ACTIVE")
    objects[1].blade_uncuttable = True
    bpy.context.view_layer.update()
    up = np.linalg.inv(np.array(view3d.region_3d.view_matrix))[:3, 1]
    wedge = stroke_across(view3d, [focus - 2.5 * right + 0.05 * up, focus + 2.5 * right - 0.05 * up])
    with bpy.context.temp_override(window=view3d.window, area=view3d.area, region=view3d.region):
        targets = blade_mode.blade_targets(bpy.context, wedge)
        assert sorted(obj.name for obj in targets) == ["Barrel", "Crate"]
        monkeypatch.setattr(preferences._Defaults, "cut_passive_bodies", True)
        targets = blade_mode.blade_targets(bpy.context, wedge)
        assert sorted(obj.name for obj in targets) == ["Barrel", "Crate", "Ground"]


def test_blade_mode_hits_geometry_nodes_instances(view3d):
    inverse_view = np.linalg.inv(np.array(view3d.region_3d.view_matrix))
    focus, right, up = np.array(view3d.region_3d.view_location), inverse_view[:3, 0], inverse_view[:3, 1]
    grid = instancing_grid(lambda kind, **options: add_mesh_primitive(kind, location=tuple(focus), **options))
    bpy.context.view_layer.update()
    wedge = stroke_across(view3d, [focus - 5.0 * right + 0.05 * up, focus + 5.0 * right - 0.05 * up])
    with bpy.context.temp_override(window=view3d.window, area=view3d.area, region=view3d.region):
        assert blade_mode.blade_targets(bpy.context, wedge) == [grid]


def add_mesh_primitive(kind, **options):
    """`bpy.ops.mesh.primitive_<kind>_add` without the `add_primitive` fixture, whose empty scene has no window."""
    getattr(bpy.ops.mesh, f"primitive_{kind}_add")(**options)
    return bpy.context.object


# -- wording ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "kind, data, message",
    [
        ("empty", lambda: None, "Thing is an empty, which has no mesh to cut"),
        ("armature", lambda: bpy.data.armatures.new("Rig"), "Thing is an armature, which has no mesh to cut"),
        ("camera", lambda: bpy.data.cameras.new("Camera"), "Thing is a camera, which has no mesh to cut"),
        ("light", lambda: bpy.data.lights.new("Light", "POINT"), "Thing is a light, which has no mesh to cut"),
    ],
)
def test_refusals_read_as_english(kind, data, message, link_object):
    obj = link_object(data(), "Thing")
    with pytest.raises(blade_slice.SliceError) as error:
        blade_slice.slice_object(obj, *PLANE, physics=False)
    assert str(error.value) == message
    with pytest.raises(ValueError, match=f"'Thing' is {message.split(' is ')[1].split(',')[0]}, which has no mesh"):
        mesh_io.read_mesh(obj)


# -- physics (the lead's: keys and children of a physics cut) ---------------------


def test_a_physics_cut_keys_nothing_into_an_action_another_object_uses(add_primitive):
    scene = bpy.context.scene
    obj = add_primitive("cube")
    obj.keyframe_insert("location", frame=1)
    obj.location.x = 1.0
    obj.keyframe_insert("location", frame=20)
    twin = obj.copy()  # a linked duplicate: the same mesh, the same action
    scene.collection.objects.link(twin)
    twin.location.y = 5.0
    assert twin.animation_data.action == obj.animation_data.action
    curves_before = sorted((fc.data_path, fc.array_index) for fc in compat.action_fcurves(twin.animation_data))
    scene.frame_set(10)
    blade_slice.slice_object(obj, obj.matrix_world.translation, (0.0, 0.0, 1.0), physics=True)
    for frame in (5, 10, 15, 30):
        scene.frame_set(frame)
        assert not twin.hide_viewport and not twin.hide_render and not twin.hide_get()
    assert sorted((fc.data_path, fc.array_index) for fc in compat.action_fcurves(twin.animation_data)) == curves_before


def test_children_of_a_physics_cut_source_keep_their_place_and_leave_the_ghost(add_primitive):
    obj = add_primitive("cube")
    child = add_primitive("uv_sphere", radius=0.1, location=(0.0, 0.0, 0.5))
    child.parent = obj
    child.matrix_parent_inverse = obj.matrix_world.inverted()
    bpy.context.view_layer.update()
    world = child.matrix_world.copy()
    upper, lower = blade_slice.slice_object(obj, (0.0, 0.0, 0.1), (0.0, 0.0, 1.0), physics=True)
    bpy.context.view_layer.update()
    assert child.parent in (upper, lower, None)
    np.testing.assert_allclose(np.array(child.matrix_world), np.array(world), atol=1e-4)
