"""`bpy.ops.blade.slice`: cut the selected objects by a world plane, headless.

Reports are read from what Blender prints in background mode ("Info: ...",
"Warning: ..."); an ERROR report makes `bpy.ops` raise RuntimeError.
"""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import bmesh  # noqa: E402  (only there with bpy)
from mathutils import Euler  # noqa: E402
from test_slice_object import (  # noqa: E402
    PLANE_TOLERANCE,
    cap_faces,
    cap_material,
    datablocks,
    faces_on_plane,
    signed_distance,
    snapshot,
    world_positions,
)

from blade_slice.cut import slicing  # noqa: E402
from blade_slice.cut.cap_material import CAP_TAG  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402
from blade_slice.ui.operators import BLADE_OT_slice  # noqa: E402

pytestmark = pytest.mark.usefixtures("registered_addon")


def select_only(*objects) -> None:
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in objects)
    bpy.context.view_layer.objects.active = objects[0] if objects else None


def reports(capfd) -> list[str]:
    return [line for line in capfd.readouterr().out.splitlines() if line.startswith(("Info:", "Warning:", "Error:"))]


# -- the operator itself ------------------------------------------------------------------


class StandInLayout:
    """Records what a `draw` puts in the redo panel; columns and rows draw into the same record."""

    def __init__(self, drawn: list):
        self.drawn = drawn

    def prop(self, data, name, **_options):
        assert name in data.bl_rna.properties, f"draw shows {name!r}, which the operator does not have"
        self.drawn.append(name)

    def prop_search(self, data, name, search_data, search_name, **_options):
        assert hasattr(search_data, search_name)
        self.prop(data, name)

    def column(self, **_options):
        return StandInLayout(self.drawn)

    row = box = column

    def label(self, **_options):
        pass

    def separator(self, **_options):
        pass


def operator_properties():
    """The RNA of the operator's properties (not of the Operator type)."""
    return bpy.ops.blade.slice.get_rna_type()


class StandInOperator:
    """What `draw` reads from an operator: its property values (defaults here) and its layout."""

    def __init__(self, layout):
        self.bl_rna = operator_properties()
        for prop in self.bl_rna.properties:
            if prop.identifier != "rna_type":
                is_array = getattr(prop, "is_array", False)
                setattr(self, prop.identifier, tuple(prop.default_array) if is_array else prop.default)
        self.layout = layout

    def draw_slice_settings(self, layout):
        BLADE_OT_slice.draw_slice_settings(self, layout)


def test_the_operator_has_undo_and_a_redo_panel_showing_every_setting(scene):
    assert hasattr(bpy.ops.blade, "slice")
    assert {"REGISTER", "UNDO"} <= set(BLADE_OT_slice.bl_options)
    drawn = []
    BLADE_OT_slice.draw(StandInOperator(StandInLayout(drawn)), bpy.context)
    properties = {prop.identifier for prop in operator_properties().properties} - {"rna_type"}
    assert sorted(drawn) == sorted(properties), "the redo panel should show each setting once"


def test_the_operator_needs_a_selection(scene):
    assert not bpy.ops.blade.slice.poll()


def test_every_selected_mesh_is_cut_and_the_fragments_are_selected(add_primitive, capfd):
    first = add_primitive("cube", location=(-3.0, 0.0, 0.0))
    second = add_primitive("uv_sphere", location=(3.0, 0.0, 0.0))
    bystander = add_primitive("cube", location=(0.0, 5.0, 0.0))
    bystander_positions = world_positions(bystander)
    select_only(first, second)
    capfd.readouterr()
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.2), plane_no=(0.0, 0.0, 1.0), physics=False) == {"FINISHED"}
    assert "Info: Cut 2 objects into 4 pieces" in reports(capfd)
    fragments = [obj for obj in bpy.data.objects if obj.get("blade_slice_source")]
    assert sorted(obj["blade_slice_source"] for obj in fragments) == ["Cube", "Cube", "Sphere", "Sphere"]
    assert set(bpy.context.selected_objects) == set(fragments)
    assert bpy.context.view_layer.objects.active in fragments
    assert {"Cube", "Sphere"}.isdisjoint(bpy.data.objects.keys())
    assert np.array_equal(world_positions(bystander), bystander_positions)
    for fragment in fragments:
        side = signed_distance(world_positions(fragment), (0.0, 0.0, 0.2), (0.0, 0.0, 1.0))
        assert side.min() > -PLANE_TOLERANCE or side.max() < PLANE_TOLERANCE
        assert fragment.data.validate(verbose=True) is False


def test_objects_moved_just_before_a_cut_of_several_are_cut_where_they_now_are(add_primitive):
    first = add_primitive("cube")
    second = add_primitive("uv_sphere")
    first.location, second.location = (4.0, 0.0, 0.0), (-4.0, 1.0, 0.0)  # no view layer update
    select_only(first, second)
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.2), plane_no=(0.0, 0.0, 1.0), physics=False) == {"FINISHED"}
    fragments = [obj for obj in bpy.data.objects if obj.get("blade_slice_source")]
    for source, (x, y) in (("Cube", (4.0, 0.0)), ("Sphere", (-4.0, 1.0))):
        for fragment in (obj for obj in fragments if obj["blade_slice_source"] == source):
            centre = world_positions(fragment).mean(axis=0)
            assert centre[:2] == pytest.approx((x, y), abs=0.05)
    # The sources are gone from the view layer too (it is updated once, after the last cut).
    assert set(bpy.context.view_layer.objects) == set(bpy.data.objects)


class StandInInvocation:
    """An operator whose properties are all unset; `execute` records the plane it is given."""

    properties = SimpleNamespace(is_property_set=lambda name: False)
    plane_co = plane_no = None

    def execute(self, context):
        return {"FINISHED"}


def test_invoked_from_a_menu_it_cuts_through_the_3d_cursor(add_primitive):
    # Headless, INVOKE_DEFAULT runs execute() directly, so invoke() is called by hand.
    name = add_primitive("cube", size=3.0).name
    cursor = bpy.context.scene.cursor
    cursor.location = (0.2, -0.3, 0.1)
    cursor.rotation_euler = Euler((0.5, 0.3, 0.0))
    normal = cursor.matrix.col[2].xyz
    invocation = StandInInvocation()
    assert BLADE_OT_slice.invoke(invocation, bpy.context, None) == {"FINISHED"}
    assert np.allclose(invocation.plane_co, cursor.location) and np.allclose(invocation.plane_no, normal)
    plane = {"plane_co": invocation.plane_co, "plane_no": invocation.plane_no}
    assert bpy.ops.blade.slice(**plane, physics=False) == {"FINISHED"}
    assert name not in bpy.data.objects
    for fragment in bpy.context.selected_objects:
        piece = snapshot(fragment)
        caps = cap_faces(piece, cap_material())
        assert len(caps) == 1
        assert np.array_equal(caps, faces_on_plane(piece, cursor.location, normal))


def test_keep_original_hides_the_source(add_primitive):
    obj = add_primitive("cube")
    assert bpy.ops.blade.slice(plane_no=(1.0, 0.0, 0.0), physics=False, keep_source=True) == {"FINISHED"}
    assert obj.name in bpy.data.objects and obj.hide_get()
    assert not obj.select_get()


def make_curve(link_object):
    data = bpy.data.curves.new("Curve", "CURVE")
    data.dimensions = "3D"
    data.bevel_depth = 0.3
    data.use_fill_caps = True
    spline = data.splines.new("POLY")
    spline.points.add(2)
    for point, co in zip(spline.points, [(-2, 0, 0, 1), (0, 1, 0, 1), (2, 0, 0, 1)]):
        point.co = co
    return link_object(data, "Curve")


def make_text(link_object):
    data = bpy.data.curves.new("Text", "FONT")
    data.body = "Blade"
    data.extrude = 0.1
    return link_object(data, "Text")


def make_metaball(link_object):
    data = bpy.data.metaballs.new("Ball")
    for x in (-0.6, 0.6):
        data.elements.new().co = (x, 0.0, 0.0)
    return link_object(data, "Ball")


def make_nurbs_surface(link_object):
    bpy.ops.surface.primitive_nurbs_surface_sphere_add()
    return bpy.context.object


def evaluated_bounds(obj) -> tuple[np.ndarray, np.ndarray]:
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    positions = np.array([tuple(evaluated.matrix_world @ v.co) for v in mesh.vertices])
    evaluated.to_mesh_clear()
    return positions.min(axis=0), positions.max(axis=0)


@pytest.mark.parametrize(
    "make", [make_curve, make_text, make_metaball, make_nurbs_surface], ids=["curve", "text", "metaball", "surface"]
)
def test_curves_text_and_metaballs_are_cut_through_their_evaluated_mesh(make, link_object):
    obj = make(link_object)
    low, high = evaluated_bounds(obj)
    plane_co = tuple(0.5 * (low + high) + [0.013, 0.0, 0.0])
    name = obj.name
    assert bpy.ops.blade.slice(plane_co=plane_co, plane_no=(1.0, 0.0, 0.0), physics=False, separate_parts=False) == {
        "FINISHED"
    }  # the letters stay one piece a side
    assert name not in bpy.data.objects
    upper, lower = sorted(bpy.context.selected_objects, key=lambda o: -world_positions(o)[:, 0].mean())
    for fragment, sign in ((upper, 1), (lower, -1)):
        assert fragment.type == "MESH" and len(fragment.data.polygons) > 0
        assert (sign * signed_distance(world_positions(fragment), plane_co, (1, 0, 0))).min() > -PLANE_TOLERANCE
        assert fragment.data.validate(verbose=True) is False
    # Together the halves span what was shown.
    assert world_positions(upper)[:, 0].max() == pytest.approx(high[0], abs=PLANE_TOLERANCE)
    assert world_positions(lower)[:, 0].min() == pytest.approx(low[0], abs=PLANE_TOLERANCE)


def test_objects_without_a_mesh_are_skipped_with_a_report(add_primitive, link_object, capfd):
    others = [
        link_object(None, "Empty"),
        link_object(bpy.data.cameras.new("Camera"), "Camera"),
        link_object(bpy.data.lights.new("Lamp", "POINT"), "Lamp"),
    ]
    cube = add_primitive("cube")
    name = cube.name
    select_only(cube, *others)
    capfd.readouterr()
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.2), physics=False) == {"FINISHED"}
    printed = reports(capfd)
    for obj in others:
        assert obj.name in bpy.data.objects
        assert any(line.startswith("Warning:") and obj.name in line for line in printed), printed
    assert "Info: Cut 1 object into 2 pieces" in printed
    assert name not in bpy.data.objects


def test_only_objects_without_a_mesh_cancels(link_object, capfd):
    link_object(None, "Empty")
    before = datablocks()
    capfd.readouterr()
    assert bpy.ops.blade.slice(physics=False) == {"CANCELLED"}
    assert any(line.startswith("Warning:") and "Empty" in line for line in reports(capfd))
    assert datablocks() == before


def test_a_plane_that_misses_cancels_with_a_report_and_changes_nothing(add_primitive, capfd):
    obj = add_primitive("cube")
    positions = world_positions(obj)
    before = datablocks()
    capfd.readouterr()
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 1.5), plane_no=(0.0, 0.0, 1.0), physics=False) == {"CANCELLED"}
    assert any(line.startswith("Info:") and "missed" in line and obj.name in line for line in reports(capfd))
    assert datablocks() == before
    assert np.array_equal(world_positions(obj), positions) and obj.select_get()


def test_a_miss_beside_a_cut_is_reported(add_primitive, capfd):
    near, far = add_primitive("cube"), add_primitive("cube", location=(0.0, 0.0, 10.0))
    select_only(near, far)
    capfd.readouterr()
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.0), physics=False) == {"FINISHED"}
    assert any("missed" in line and far.name in line for line in reports(capfd))
    assert far.name in bpy.data.objects


def test_edit_mode_changes_are_cut(add_primitive):
    obj = add_primitive("cube")
    bpy.ops.object.mode_set(mode="EDIT")
    bm = bmesh.from_edit_mesh(obj.data)
    for vert in bm.verts:
        if vert.co.x > 0:
            vert.co.x = 4.0
    bmesh.update_edit_mesh(obj.data)
    assert bpy.context.mode == "EDIT_MESH" and bpy.ops.blade.slice.poll()
    # At x = 3 the plane would miss the cube as it was before the edit.
    assert bpy.ops.blade.slice(plane_co=(3.0, 0.0, 0.0), plane_no=(1.0, 0.0, 0.0), physics=False) == {"FINISHED"}
    assert bpy.context.mode == "OBJECT"
    upper, lower = sorted(bpy.context.selected_objects, key=lambda o: -world_positions(o)[:, 0].max())
    assert world_positions(upper)[:, 0].max() == pytest.approx(4.0, abs=PLANE_TOLERANCE)
    assert world_positions(lower)[:, 0].min() == pytest.approx(-1.0, abs=PLANE_TOLERANCE)
    assert world_positions(lower)[:, 0].max() == pytest.approx(3.0, abs=PLANE_TOLERANCE)


@pytest.mark.parametrize("plane_co", [(9.0, 0.0, 0.0), (0.0, 0.0, 0.0)])
def test_a_cut_in_edit_mode_that_makes_nothing_leaves_edit_mode_on(add_primitive, plane_co, monkeypatch):
    obj = add_primitive("cube")
    if plane_co == (0.0, 0.0, 0.0):  # a cut that fails inside the core

        def failing(*args, **kwargs):
            raise ValueError("no cut today")

        monkeypatch.setattr(slicing, "slice_mesh", failing)
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.blade.slice(plane_co=plane_co, plane_no=(1.0, 0.0, 0.0), physics=False) == {"CANCELLED"}
    assert bpy.context.mode == "EDIT_MESH" and bpy.context.edit_object == obj
    bpy.ops.object.mode_set(mode="OBJECT")
    assert len(obj.data.polygons) == 6


def test_a_cap_material_chosen_by_name(add_primitive):
    name = add_primitive("cube").name
    steel = bpy.data.materials.new("Steel")
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.3), physics=False, cap_material="Steel") == {"FINISHED"}
    assert name not in bpy.data.objects
    for fragment in bpy.context.selected_objects:
        piece = snapshot(fragment)
        assert np.array_equal(cap_faces(piece, steel), faces_on_plane(piece, (0.0, 0.0, 0.3), (0.0, 0.0, 1.0)))
    assert "Blade Cap" not in bpy.data.materials


def test_a_cut_of_several_objects_makes_one_shared_cap_material_for_all_their_caps(add_primitive):
    # The first cut makes it; the others find it once (`pipeline.with_shared_cap_material`).
    objects = [add_primitive("cube", location=(3.0 * k, 0.0, 0.0)) for k in range(3)]
    select_only(*objects)
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.3), physics=False) == {"FINISHED"}
    shared = [material for material in bpy.data.materials if material.get(CAP_TAG)]
    assert len(shared) == 1
    assert len(bpy.context.selected_objects) == 6
    for fragment in bpy.context.selected_objects:
        piece = snapshot(fragment)
        assert np.array_equal(cap_faces(piece, shared[0]), faces_on_plane(piece, (0.0, 0.0, 0.3), (0.0, 0.0, 1.0)))


def test_an_unknown_cap_material_is_an_error_and_cuts_nothing(add_primitive):
    obj = add_primitive("cube")
    before = datablocks()
    with pytest.raises(RuntimeError, match="Nonexistent"):
        bpy.ops.blade.slice(physics=False, cap_material="Nonexistent")
    assert datablocks() == before and obj.name in bpy.data.objects


@pytest.mark.parametrize("plane_no", [(0.0, 0.0, 0.0), (math.nan, 0.0, 1.0)], ids=["zero", "nan"])
def test_a_bad_normal_is_an_error_and_cuts_nothing(plane_no, add_primitive):
    add_primitive("cube")
    before = datablocks()
    with pytest.raises(RuntimeError, match="(?i)normal"):
        bpy.ops.blade.slice(plane_no=plane_no, physics=False)
    assert datablocks() == before


def test_without_caps_the_halves_stay_open(add_primitive):
    add_primitive("cube")
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.3), physics=False, cap=False) == {"FINISHED"}
    for fragment in bpy.context.selected_objects:
        # Five faces of the cube, four of them cut; none on the plane.
        assert len(fragment.data.polygons) == 5
        assert len(faces_on_plane(snapshot(fragment), (0.0, 0.0, 0.3), (0.0, 0.0, 1.0))) == 0


# -- physics (smoke) -----------------------------------------------------------------------


def test_fragments_become_rigid_bodies_that_move_apart(add_primitive):
    add_primitive("cube")
    scene = bpy.context.scene
    scene.frame_set(1)
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.0), separation_speed=3.0) == {"FINISHED"}
    fragments = list(bpy.context.selected_objects)
    assert len(fragments) == 2
    world = scene.rigidbody_world
    assert world is not None and world.collection is not None
    start = {fragment.name: fragment.matrix_world.translation.copy() for fragment in fragments}
    for fragment in fragments:
        assert fragment.rigid_body is not None and fragment.rigid_body.type == "ACTIVE"
        assert fragment.name in world.collection.objects
        assert fragment.rigid_body.mass > 0
    for frame in range(scene.frame_current + 1, scene.frame_current + 6):
        scene.frame_set(frame)
    upper, lower = sorted(fragments, key=lambda o: -start[o.name].z)
    gap_before = (start[upper.name] - start[lower.name]).z
    gap_after = (upper.matrix_world.translation - lower.matrix_world.translation).z
    assert gap_after > gap_before + 0.1, "the halves should fly apart along the normal"


@pytest.mark.parametrize("failing_first", [True, False], ids=["failing object first", "failing object last"])
def test_a_failure_on_one_object_leaves_the_others_cut(failing_first, add_primitive, monkeypatch, capfd):
    names = ["Second", "First"] if failing_first else ["First", "Second"]
    objects = {}
    for x, name in enumerate(names):
        objects[name] = add_primitive("cube", location=(4.0 * x, 0.0, 0.0))
        objects[name].name = name
    select_only(*objects.values())
    write_mesh, calls = mesh_io.write_mesh, []

    def fail_on_the_second_half_of_second(data, name, *args, **kwargs):
        calls.append(name)
        if name == "Second_fragment" and calls.count(name) == 2:
            raise ValueError("bad data")
        return write_mesh(data, name, *args, **kwargs)

    monkeypatch.setattr(mesh_io, "write_mesh", fail_on_the_second_half_of_second)
    capfd.readouterr()
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.2), physics=False) == {"FINISHED"}
    assert any(line.startswith("Warning:") and "Second" in line and "bad data" in line for line in reports(capfd))
    cut = [obj for obj in bpy.data.objects if obj.get("blade_slice_source")]
    assert sorted(obj["blade_slice_source"] for obj in cut) == ["First", "First"]
    assert set(bpy.context.selected_objects) == set(cut)
    assert "Second" in bpy.data.objects and "First" not in bpy.data.objects
    assert None not in list(bpy.context.view_layer.objects)


def invalid_mesh_object(link_object):
    """A tetrahedron whose first face uses vertex 0 twice, written past Blender's checks as a script may."""
    mesh = bpy.data.meshes.new("Invalid")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)], [], [(0, 1, 2), (0, 1, 3), (1, 2, 3), (0, 2, 3)])
    corner_verts = np.zeros(12, np.int32)
    mesh.attributes[".corner_vert"].data.foreach_get("value", corner_verts)
    corner_verts[1] = corner_verts[0]
    mesh.attributes[".corner_vert"].data.foreach_set("value", corner_verts)
    return link_object(mesh, "Invalid")


def test_a_mesh_the_core_refuses_is_reported_by_name_and_nothing_changes(link_object, capfd):
    """A slice skips it with a warning; a shatter (one object) stops with the error, as Blender raises it here."""
    obj = invalid_mesh_object(link_object)
    before = datablocks()
    message = "Invalid: face 0 uses vertex 0 twice; a face's corners are distinct (Mesh.validate() repairs it)"
    capfd.readouterr()
    assert bpy.ops.blade.slice(plane_co=(0.0, 0.0, 0.3), plane_no=(0.0, 0.0, 1.0), physics=False) == {"CANCELLED"}
    assert any(line.startswith("Warning:") and message in line for line in reports(capfd))
    with pytest.raises(RuntimeError, match=re.escape(message)):
        bpy.ops.blade.shatter(pieces=4, physics=False)
    assert datablocks() == before and obj.name in bpy.data.objects
