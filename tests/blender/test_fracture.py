"""Voronoi fracture in Blender: cells of the reference models, every selected object, the output collection,
interior vertex groups and sharp edges, point sources Blender holds (particles, annotations), and glue.

Pieces are judged by what Blender holds afterwards: read back with `mesh_io`,
placed by their `matrix_world`, checked by `Mesh.validate` and by bmesh.
Touching is judged independently of the fracture's own contact finding: two
cells touch when they share a position (the corners of their common cap).
"""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.core.fracture.fracture import FractureOptions  # noqa: E402
from blade_slice.cut.fragments import ROOT_KEY  # noqa: E402
from blade_slice.cut.shatter import OutputOptions, shatter_object, shatter_objects  # noqa: E402
from blade_slice.cut.slicing import slice_object  # noqa: E402
from blade_slice.physics import glue  # noqa: E402
from tests.support.pieces import is_closed, world_positions, world_volume  # noqa: E402
from tests.support.reference_models import REFERENCE_MODELS, reference_model  # noqa: E402

VOLUME_RELATIVE = 1e-5  # positions are float32 in object space
VORONOI = FractureOptions(pattern="VORONOI")

pytestmark = pytest.mark.usefixtures("registered_addon")


def pieces_of(source_name: str) -> list:
    return [obj for obj in bpy.data.objects if obj.type == "MESH" and obj.get(ROOT_KEY) == source_name]


def touching_pairs(pieces: list, tolerance: float) -> set:
    positions = [world_positions(p) for p in pieces]
    pairs = set()
    for i in range(len(pieces)):
        for j in range(i + 1, len(pieces)):
            gaps = np.sqrt(((positions[i][:, None, :] - positions[j][None, :, :]) ** 2).sum(axis=2))
            if gaps.min() <= tolerance:
                pairs.add(frozenset((pieces[i].name, pieces[j].name)))
    return pairs


def glued_pairs() -> set:
    return {
        frozenset((e.rigid_body_constraint.object1.name, e.rigid_body_constraint.object2.name))
        for e in bpy.data.objects
        if e.get(glue.GLUE_KEY)
    }


@pytest.fixture
def model(object_from_mesh_data):
    def make(name: str):
        obj = object_from_mesh_data(reference_model(name), name)
        obj.location = (1.0, -2.0, 0.5)
        obj.scale = (2.0, 2.0, 2.0)
        bpy.context.view_layer.update()
        return obj

    return make


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_voronoi_pieces_of_the_models_are_valid_closed_and_add_up(model, name):
    obj = model(name)
    source_volume = world_volume(obj)
    pieces = shatter_object(obj, 10, seed=3, fracture=VORONOI, physics=False)
    assert len(pieces) >= 10
    assert name not in bpy.data.objects
    total = 0.0
    for piece in pieces:
        assert piece.data.validate(verbose=True) is False
        assert is_closed(piece.data)
        total += world_volume(piece)
    assert total == pytest.approx(source_volume, rel=VOLUME_RELATIVE)


def test_the_operator_shatters_every_selected_object_into_the_named_collection(add_primitive, model):
    cube = add_primitive("cube", location=(4.0, 0.0, 0.0))
    sphere = add_primitive("uv_sphere", location=(-4.0, 0.0, 0.0))
    fandisk = model("fandisk")
    for obj in (cube, sphere, fandisk):
        obj.select_set(True)
    names = [obj.name for obj in (cube, sphere, fandisk)]
    result = bpy.ops.blade.shatter(pattern="VORONOI", pieces=6, seed=2, physics=False, collection="Debris")
    assert result == {"FINISHED"}
    debris = bpy.data.collections["Debris"]
    assert debris.name in bpy.context.scene.collection.children
    for name in names:
        assert name not in bpy.data.objects
        pieces = pieces_of(name)
        assert len(pieces) == 6  # convex (and fandisk, in one part per cell): exactly the count
        assert all(piece.users_collection == (debris,) for piece in pieces)
    assert set(bpy.context.selected_objects) == set(debris.objects)


def test_the_same_seed_gives_the_same_pieces(model):
    """(Built from the model's own arrays: `primitive_uv_sphere_add` orders its corners differently from run
    to run.)"""
    shapes = []
    for _ in range(2):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        model("spot")
        assert bpy.ops.blade.shatter(pattern="VORONOI", pieces=7, seed=5, noise=0.02, physics=False) == {"FINISHED"}
        shapes.append({p.name: world_positions(p) for p in pieces_of("spot")})
    assert shapes[0].keys() == shapes[1].keys()
    for name, positions in shapes[0].items():
        np.testing.assert_array_equal(positions, shapes[1][name])


def test_interior_vertex_group_and_no_sharp_edges(add_primitive):
    cube = add_primitive("cube")
    output = OutputOptions(interior_group="Inside", sharp_edges=False)
    pieces = shatter_object(cube, 5, seed=1, fracture=VORONOI, output=output, physics=False)
    for piece in pieces:
        mesh = piece.data
        group = piece.vertex_groups["Inside"]
        in_group = {v.index for v in mesh.vertices if any(g.group == group.index for g in v.groups)}
        cap_slot = next(
            i for i, slot in enumerate(piece.material_slots) if slot.material and "Cap" in slot.material.name
        )
        cap_vertices = {v for polygon in mesh.polygons if polygon.material_index == cap_slot for v in polygon.vertices}
        assert in_group == cap_vertices and cap_vertices
        sharp = mesh.attributes.get("sharp_edge")
        assert sharp is None or not any(value.value for value in sharp.data)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    cube = add_primitive("cube")
    for piece in shatter_object(cube, 5, seed=1, fracture=VORONOI, physics=False):
        assert any(value.value for value in piece.data.attributes["sharp_edge"].data)


def test_particles_are_a_point_source(add_primitive):
    cube = add_primitive("cube")
    cube.modifiers.new("Points", "PARTICLE_SYSTEM")
    settings = cube.particle_systems[0].settings
    settings.count, settings.frame_start, settings.frame_end = 12, 1, 1
    settings.emit_from, settings.distribution = "VOLUME", "RAND"
    bpy.context.scene.frame_set(2)
    pieces = shatter_object(cube, 12, seed=1, fracture=FractureOptions("VORONOI", "PARTICLES"), physics=False)
    assert len(pieces) == 12
    assert sum(world_volume(p) for p in pieces) == pytest.approx(8.0, rel=VOLUME_RELATIVE)


def add_pencil_stroke(points: list) -> None:
    """A stroke through `points` (world space): an annotation in 4.2, a grease pencil object in 5.0 (its
    annotation strokes cannot be made from Python); both are point sources."""
    scene = bpy.context.scene
    frame = bpy.data.grease_pencils.new("Notes").layers.new("Note").frames.new(1)
    if hasattr(frame, "drawing"):  # grease pencil 3 (5.0): an object, moved, so its own space counts
        frame.drawing.add_strokes([len(points)])
        pencil = bpy.data.objects.new("Notes", frame.id_data)
        pencil.location = (0.0, 0.0, 1.0)
        scene.collection.objects.link(pencil)
        for point, co in zip(frame.drawing.strokes[0].points, points):
            point.position = (co[0], co[1], co[2] - 1.0)
        return
    scene.grease_pencil = frame.id_data
    stroke = frame.strokes.new()
    stroke.points.add(len(points))
    for point, co in zip(stroke.points, points):
        point.co = co


def test_grease_pencil_strokes_are_a_point_source(add_primitive):
    cube = add_primitive("cube", location=(0.0, 0.0, 3.0))
    add_pencil_stroke([(x, 0.2 * x, 3.0 + 0.1 * x) for x in np.linspace(-0.8, 0.8, 5)])
    pieces = shatter_object(cube, 20, seed=1, fracture=FractureOptions("VORONOI", "PENCIL"), physics=False)
    assert len(pieces) == 5  # as many as the stroke has points
    centres = sorted(float(p.matrix_world.translation.x) for p in pieces)
    assert centres == sorted(centres) and centres[0] < -0.4 < 0.4 < centres[-1]


def test_a_point_source_without_points_is_refused(add_primitive):
    cube = add_primitive("cube")
    with pytest.raises(RuntimeError, match="no particles"):
        bpy.ops.blade.shatter(pattern="VORONOI", source="PARTICLES", physics=False)
    assert cube.name in bpy.data.objects and not pieces_of(cube.name)


# -- glue ---------------------------------------------------------------------------------


def glued_cube(add_primitive, pieces: int = 8, threshold: float = 25.0):
    cube = add_primitive("cube", location=(0.0, 0.0, 1.0))
    output = OutputOptions(glue=threshold)
    return shatter_object(cube, pieces, seed=4, fracture=VORONOI, output=output, start_deactivated=True)


def test_glue_joins_exactly_the_touching_pieces(add_primitive):
    pieces = glued_cube(add_primitive)
    assert glued_pairs() == touching_pairs(pieces, 1e-5)
    world = bpy.context.scene.rigidbody_world
    for empty in (e for e in bpy.data.objects if e.get(glue.GLUE_KEY)):
        constraint = empty.rigid_body_constraint
        assert constraint.type == "FIXED" and constraint.use_breaking
        assert constraint.breaking_threshold == pytest.approx(25.0)
        assert empty.name in world.constraints.objects
        assert empty.users_collection[0].name == "Scene Collection Glue" or empty.name in world.constraints.objects


@pytest.mark.parametrize("threshold, holds", [(1e6, True), (1.0, False), (0.0, False)])
def test_glue_holds_the_pieces_to_one_held_still_until_it_breaks(add_primitive, threshold, holds):
    """The top piece is passive: strongly glued, the others hang from it; glued weakly (pieces of about a
    tonne) the glue breaks at once, and without glue they fall."""
    pieces = glued_cube(add_primitive, threshold=threshold)
    assert bool(glued_pairs()) == (threshold > 0)
    scene = bpy.context.scene
    anchor = max(pieces, key=lambda p: p.matrix_world.translation.z)
    for piece in pieces:
        piece.rigid_body.use_start_deactivated = False
    anchor.rigid_body.type = "PASSIVE"
    before = {p.name: p.matrix_world.translation.z for p in pieces}
    for frame in range(scene.frame_start, scene.frame_start + 25):
        scene.frame_set(frame)
    drops = [before[p.name] - p.matrix_world.translation.z for p in pieces if p is not anchor]
    if holds:
        assert max(drops) < 0.02
    else:
        assert min(drops) > 0.1


def test_a_cut_breaks_the_glue_it_crosses_and_no_other(add_primitive):
    pieces = glued_cube(add_primitive)
    pairs = glued_pairs()
    target = max(pieces, key=lambda p: sum(p.name in pair for pair in pairs))
    crossed = {pair for pair in pairs if target.name in pair}
    assert crossed
    name = target.name
    centre = tuple(target.matrix_world.translation)
    assert slice_object(target, centre, (0.3, 0.2, 1.0), physics=False) is not None
    assert name not in bpy.data.objects
    assert glued_pairs() == pairs - crossed


def test_a_cut_with_physics_switches_the_glue_off_from_its_frame(add_primitive):
    pieces = glued_cube(add_primitive)
    scene = bpy.context.scene
    scene.frame_set(10)
    pairs = glued_pairs()
    target = max(pieces, key=lambda p: sum(p.name in pair for pair in pairs))
    slice_object(target, tuple(target.matrix_world.translation), (0.0, 0.0, 1.0), physics=True)
    held = [e for e in bpy.data.objects if e.get(glue.GLUE_KEY) and target in glue_ends(e)]
    assert held
    for empty in held:
        curve = (
            empty.animation_data.action.fcurves.find("rigid_body_constraint.enabled") if _has_fcurves(empty) else None
        )
        if curve is not None:
            assert curve.evaluate(9) == 1.0 and curve.evaluate(10) == 0.0
        scene.frame_set(12)
        assert empty.rigid_body_constraint.enabled is False


def glue_ends(empty) -> tuple:
    return empty.rigid_body_constraint.object1, empty.rigid_body_constraint.object2


def _has_fcurves(empty) -> bool:
    action = empty.animation_data and empty.animation_data.action
    return bool(action) and hasattr(action, "fcurves")


def test_glue_needs_physics(add_primitive):
    cube = add_primitive("cube")
    with pytest.raises(RuntimeError, match="turn Physics on"):
        bpy.ops.blade.shatter(pattern="VORONOI", use_glue=True, physics=False)
    assert cube.name in bpy.data.objects


def test_shatter_objects_refuses_all_when_one_cannot_be_cut(add_primitive):
    cube = add_primitive("cube")
    empty = bpy.data.objects.new("Nothing", None)
    bpy.context.scene.collection.objects.link(empty)
    with pytest.raises(Exception, match="Nothing"):
        shatter_objects([cube, empty], 4, fracture=VORONOI, physics=False)
    assert cube.name in bpy.data.objects and not pieces_of(cube.name)


def test_every_fracture_property_has_a_tooltip_with_its_default():
    properties = bpy.ops.blade.shatter.get_rna_type().properties
    new = (
        "pieces", "seed", "pattern", "source", "noise", "cursor_radius", "margin", "jitter", "min_size",
        "align_to_view", "recursion", "recursion_pieces", "recursion_chance", "recursion_order", "recursion_limit",
        "collection", "interior_group", "sharp_edges", "use_glue", "glue_threshold", "start_deactivated",
    )  # fmt: skip
    for name in new:
        description = properties[name].description
        assert "Default" in description, name
        if properties[name].subtype == "DISTANCE":
            assert "world units" in description, name  # lengths say what they are measured in
