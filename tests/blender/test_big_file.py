"""Cuts in a file of many other objects: the same pieces, bodies and selection as anywhere, and a stroke's or a
shatter's bodies placed by one depsgraph update (each update after a link rebuilds relations through every object
of the file)."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.core.mesh.mass import volumes_and_centers  # noqa: E402
from blade_slice.cut import slicing  # noqa: E402
from blade_slice.cut.shatter import OutputOptions, shatter_objects  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402
from blade_slice.physics import collision_shapes, glue, rigid_bodies  # noqa: E402
from blade_slice.ui.operators import cut_objects  # noqa: E402

pytestmark = pytest.mark.usefixtures("registered_addon")

OTHERS = 400  # empty mesh objects sharing one mesh, over COLLECTIONS collections
COLLECTIONS = 8
NORMAL = (0.0, 0.3, 1.0)


@pytest.fixture
def big_file():
    """A scene with a rigid body world, OTHERS other objects, and four spheres in a row; returns the spheres."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    rigid_bodies.ensure_rigid_body_world(scene)
    mesh = bpy.data.meshes.new("other")
    holders = [bpy.data.collections.new(f"Kit {k}") for k in range(COLLECTIONS)]
    for holder in holders:
        scene.collection.children.link(holder)
    for k in range(OTHERS):
        holders[k % COLLECTIONS].objects.link(bpy.data.objects.new(f"Kit part {k}", mesh))
    props = []
    for k in range(4):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=96, ring_count=48, radius=0.5, location=(1.2 * k, 0, 1))
        props.append(bpy.context.object)
    bpy.context.view_layer.update()
    return props


def volume(obj):
    """The world-space volume `obj`'s mesh encloses."""
    data, _ = mesh_io.read_mesh(obj)
    ((local, _),) = volumes_and_centers([data])
    return abs(local) * abs(np.linalg.det(np.array(obj.matrix_world)[:3, :3]))


def stroke(props, **options):
    """Cut `props` as a blade stroke does; returns the pieces, the reports and how many depsgraph updates ran,
    counting the one after the stroke."""
    reports, updates = [], []

    def counting(_scene, _depsgraph):
        updates.append(1)

    bpy.app.handlers.depsgraph_update_post.append(counting)
    try:
        options = slicing.SliceOptions(**options)
        made = cut_objects(bpy.context, props, (0.0, 0.0, 1.0), NORMAL, options, lambda _, text: reports.append(text))
        bpy.context.view_layer.update()  # as the event loop does after an operator: nothing should be left for it
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(counting)
    return made, reports, len(updates)


def test_a_stroke_with_physics_makes_every_body_in_one_update_and_they_part(big_file):
    scene = bpy.context.scene
    volumes = {prop.name: volume(prop) for prop in big_file}
    others = {obj.name for obj in bpy.data.objects if obj.name.startswith("Kit part")}
    made, reports, updates = stroke(big_file)
    assert len(made) == 8, reports
    assert updates == 1  # all four cuts' links, parents, keys and the selection evaluated together
    for prop in big_file:
        pieces = [piece for piece in made if piece["blade_slice_source"] == prop.name]
        assert len(pieces) == 2
        assert sum(volume(piece) for piece in pieces) == pytest.approx(volumes[prop.name], rel=1e-6)
        assert prop.name in bpy.data.objects and prop.hide_viewport  # launched: the source stays, keyed hidden
    helpers = [(piece, helper) for piece in made for helper in collision_shapes.collision_helpers(piece)]
    assert helpers, "the pieces have hulls of their own: nothing shows the placement"
    for piece, helper in helpers:  # placed: evaluated onto their pieces before the next step
        np.testing.assert_allclose(np.array(helper.matrix_world), np.array(piece.matrix_world), atol=1e-6)
    assert all(piece.rigid_body is not None and piece.rigid_body.type == "ACTIVE" for piece in made)
    assert {obj.name for obj in bpy.context.selected_objects} == {piece.name for piece in made}
    assert bpy.context.view_layer.objects.active == made[0]
    assert {obj.name for obj in bpy.data.objects if obj.name.startswith("Kit part")} == others

    normal = np.array(NORMAL) / np.linalg.norm(NORMAL)

    def spread():
        return [
            float(np.dot(np.array(upper.matrix_world.translation) - np.array(lower.matrix_world.translation), normal))
            for upper, lower in zip(made[0::2], made[1::2])
        ]

    at_cut = spread()
    for frame in range(scene.frame_current + 1, scene.frame_current + 8):
        scene.frame_set(frame)
    assert all(after > before + 0.01 for before, after in zip(at_cut, spread()))


def test_a_cut_without_physics_in_a_big_file_removes_the_sources_and_selects_the_pieces(big_file):
    names = [prop.name for prop in big_file]
    meshes = len(bpy.data.meshes)
    objects = len(bpy.data.objects)
    made, reports, updates = stroke(big_file, physics=False)
    assert len(made) == 8, reports
    assert updates == 1  # the removals, the links and the selection
    assert not any(name in bpy.data.objects for name in names)
    assert len(bpy.data.objects) == objects + 4 and len(bpy.data.meshes) == meshes + 4  # the sources' meshes went
    assert None not in bpy.context.view_layer.objects[:]
    assert all(piece.name.startswith(f"{piece['blade_slice_root']}_fragment") for piece in made)
    assert all(piece.rigid_body is None for piece in made)
    assert {obj.name for obj in bpy.context.selected_objects} == {piece.name for piece in made}
    for piece in made:
        assert not piece.data.validate(verbose=False)


def test_the_operator_cuts_the_selection_in_a_big_file_and_undo_brings_it_back(big_file):
    for prop in big_file:
        prop.select_set(True)
    names = sorted(prop.name for prop in big_file)
    bpy.ops.ed.undo_push(message="before")
    result = bpy.ops.blade.slice(plane_co=(0.0, 0.0, 1.0), plane_no=NORMAL, physics=False)
    assert result == {"FINISHED"}
    assert len(bpy.context.selected_objects) == 8
    bpy.ops.ed.undo_push(message="Slice")  # what the event loop does after the operator, headless by hand
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert sorted(obj.name for obj in bpy.data.objects if obj.name.startswith("Sphere")) == names
    assert len([obj for obj in bpy.data.objects if obj.name.startswith("Kit part")]) == OTHERS


def test_blade_mode_reads_the_candidates_boxes_and_matrices_as_each_object_gives_them(big_file):
    from blade_slice.ui.blade_mode import bounds_and_matrices

    for k, obj in enumerate(bpy.data.objects):  # turned, scaled, moved: every matrix different
        obj.location = (k * 0.1, -k * 0.05, 0.02 * k)
        obj.rotation_euler = (0.01 * k, 0.3, -0.02 * k)
        obj.scale = (1.0, 1.0 + 0.01 * k, 0.5)
    bpy.context.view_layer.update()
    chosen = list(bpy.context.view_layer.objects)[::37][::-1] + big_file  # any order, not the layer's
    corners, matrices = bounds_and_matrices(bpy.context.view_layer, chosen)
    np.testing.assert_array_equal(corners, np.array([[tuple(c) for c in obj.bound_box] for obj in chosen]))
    np.testing.assert_array_equal(matrices, np.array([np.array(obj.matrix_world) for obj in chosen]))
    assert np.ptp(corners[-1], axis=0) == pytest.approx([1.0, 1.0, 1.0], rel=1e-3)  # the spheres' own bounds


def counted_updates(run):
    """What `run()` returns and how many depsgraph updates ran, counting the one after it (the event loop's)."""
    updates = []

    def counting(_scene, _depsgraph):
        updates.append(1)

    bpy.app.handlers.depsgraph_update_post.append(counting)
    try:
        result = run()
        bpy.context.view_layer.update()
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(counting)
    return result, len(updates)


def test_a_glued_shatter_with_physics_places_every_piece_and_its_glue_in_one_rebuild_and_the_glue_holds(big_file):
    scene = bpy.context.scene
    props = big_file[:3]
    volumes = {prop.name: volume(prop) for prop in props}
    made, updates = counted_updates(
        lambda: shatter_objects(props, 6, seed=3, output=OutputOptions(glue=1e6), physics=True)
    )
    # One update places every helper, gives every glue its constraint and drops the sources; setting the
    # constraints (`Glue.fix`) leaves a light one, with no relations to rebuild.
    assert updates == 2
    assert not any(name in bpy.data.objects for name in volumes)  # the first frame: nothing shows them again
    assert None not in bpy.context.view_layer.objects[:]
    for name, whole in volumes.items():
        pieces = [piece for piece in made if piece["blade_slice_source"] == name]
        assert len(pieces) >= 6
        assert sum(volume(piece) for piece in pieces) == pytest.approx(whole, rel=1e-6)
    helpers = [(piece, helper) for piece in made for helper in collision_shapes.collision_helpers(piece)]
    assert helpers, "the pieces have hulls of their own: nothing shows the placement"
    for piece, helper in helpers:
        np.testing.assert_allclose(np.array(helper.matrix_world), np.array(piece.matrix_world), atol=1e-6)
    empties = [obj for obj in bpy.data.objects if obj.get(glue.GLUE_KEY)]
    for empty in empties:
        constraint = empty.rigid_body_constraint
        assert constraint is not None and constraint.type == "FIXED" and constraint.use_breaking
        assert constraint.breaking_threshold == pytest.approx(1e6)
        assert constraint.object1["blade_slice_source"] == constraint.object2["blade_slice_source"]
        assert empty.name in scene.rigidbody_world.constraints.objects
    assert {empty.rigid_body_constraint.object1["blade_slice_source"] for empty in empties} == set(volumes)

    # Each prop's top piece held still: glued, the others hang from it (unglued they would fall some 4 m).
    anchors = [
        max((p for p in made if p["blade_slice_source"] == name), key=lambda p: p.location.z) for name in volumes
    ]
    for anchor in anchors:
        anchor.rigid_body.type = "PASSIVE"
    before = {piece.name: piece.matrix_world.translation.z for piece in made}
    for frame in range(scene.frame_current + 1, scene.frame_current + 25):
        scene.frame_set(frame)
    drops = [before[piece.name] - piece.matrix_world.translation.z for piece in made if piece not in anchors]
    assert max(drops) < 0.02


def test_the_shatter_operator_in_a_big_file_selects_its_glued_pieces_in_one_rebuild_and_undo_brings_it_back(
    big_file,
):
    for prop in big_file[:2]:
        prop.select_set(True)
    names = sorted(prop.name for prop in big_file)
    bpy.context.view_layer.update()
    bpy.ops.ed.undo_push(message="before")
    result, updates = counted_updates(lambda: bpy.ops.blade.shatter(pieces=5, use_glue=True, physics=True))
    assert result == {"FINISHED"}
    assert updates == 2  # the placement with the selection, and the glue's settings
    selected = bpy.context.selected_objects
    assert len(selected) >= 10 and all(obj.get("blade_slice_source") in names for obj in selected)
    assert bpy.context.view_layer.objects.active in selected
    assert all(obj.rigid_body_constraint is not None for obj in bpy.data.objects if obj.get(glue.GLUE_KEY))
    bpy.ops.ed.undo_push(message="Shatter")  # what the event loop does after the operator, headless by hand
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert sorted(obj.name for obj in bpy.data.objects if obj.name.startswith("Sphere")) == names
    assert not [obj for obj in bpy.data.objects if obj.get(glue.GLUE_KEY)]
    assert len([obj for obj in bpy.data.objects if obj.name.startswith("Kit part")]) == OTHERS
