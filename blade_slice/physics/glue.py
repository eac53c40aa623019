"""Glue: breakable Fixed rigid body constraints between pieces whose caps touch, and their breaking by cuts.

Each constraint is an empty between the two pieces, in the collection the
shatter names (`<collection> Glue`) and in the rigid body world's constraint
collection, which is what Blender simulates. A cut through a glued piece
(blade mode, `blade.slice`) breaks the glue it crosses: the piece's
constraints are switched off from the cut's frame on (keyed, so a replay
still holds them together before), or removed when the piece is gone.
"""

from __future__ import annotations

import bpy

GLUE_KEY = "blade_slice_glue"  # marks the constraint empties glue made
DEFAULT_CONSTRAINTS_NAME = "RigidBodyConstraints"  # what Blender names the world's constraint collection


def glue_pieces(
    scene: bpy.types.Scene,
    pieces: list[bpy.types.Object],
    pairs: list[tuple[int, int]],
    threshold: float,
    collection_name: str,
) -> list[bpy.types.Object]:
    """A Fixed constraint breaking at `threshold` (Blender's impulse units) for each (a, b) index pair of
    `pieces`; returns the new empties. The scene needs a rigid body world."""
    world = scene.rigidbody_world
    if world is None:
        raise ValueError("glue needs a rigid body world (pieces with physics)")
    if world.constraints is None:
        world.constraints = bpy.data.collections.new(DEFAULT_CONSTRAINTS_NAME)
    collection = bpy.data.collections.get(collection_name)
    if collection is None:
        collection = bpy.data.collections.new(collection_name)
        scene.collection.children.link(collection)
    made = []
    for a, b in pairs:
        first, second = pieces[a], pieces[b]
        empty = bpy.data.objects.new(f"Glue {first.name} {second.name}", None)
        empty.empty_display_size = 0.05
        empty.location = (first.matrix_world.translation + second.matrix_world.translation) / 2
        empty[GLUE_KEY] = True
        collection.objects.link(empty)
        world.constraints.objects.link(empty)
        made.append(empty)
    view_layer = bpy.context.view_layer
    assert view_layer is not None
    view_layer.update()  # Blender gives an object in the constraint collection its constraint here
    for empty, (a, b) in zip(made, pairs):
        constraint = empty.rigid_body_constraint
        assert constraint is not None
        constraint.type = "FIXED"
        constraint.object1, constraint.object2 = pieces[a], pieces[b]
        constraint.use_breaking = True
        constraint.breaking_threshold = threshold
    return made


def break_glue(source_name: str, _upper: object, _lower: object, _plane_co: object, _plane_no: object) -> None:
    """A slice listener: the glue of the piece just cut breaks at this frame (removed if the piece is gone)."""
    scene = bpy.context.scene
    world = scene.rigidbody_world if scene is not None else None
    if scene is None or world is None or world.constraints is None:
        return  # glue lives in the world's constraint collection: no collection, no glue to break
    source = bpy.data.objects.get(source_name)
    # The world's constraints, not every object of the file: each cut of a stroke calls this
    for empty in [e for e in world.constraints.all_objects if e.get(GLUE_KEY)]:
        constraint = empty.rigid_body_constraint
        ends = (constraint.object1, constraint.object2) if constraint is not None else (None, None)
        if source is not None and source in ends:
            _switch_off(empty, scene.frame_current, scene.frame_start)
        elif None in ends:  # the cut piece was deleted
            bpy.data.objects.remove(empty)


def _switch_off(empty: bpy.types.Object, frame: int, first: int) -> None:
    constraint = empty.rigid_body_constraint
    assert constraint is not None
    if frame <= first:
        constraint.enabled = False
        return
    constraint.enabled = True
    empty.keyframe_insert("rigid_body_constraint.enabled", frame=frame - 1)
    constraint.enabled = False
    empty.keyframe_insert("rigid_body_constraint.enabled", frame=frame)
