"""Glue: breakable Fixed rigid body constraints between pieces whose caps touch, and their breaking by cuts.

Each constraint is an empty between the two pieces, in the collection the
shatter names (`<collection> Glue`) and in the rigid body world's constraint
collection, which is what Blender simulates. A cut through a glued piece
(blade mode, `blade.slice`) breaks the glue it crosses: the piece's
constraints are switched off from the cut's frame on (keyed, so a replay
still holds them together before), or removed when the piece is gone.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

GLUE_KEY = "blade_slice_glue"  # marks the constraint empties glue made
DEFAULT_CONSTRAINTS_NAME = "RigidBodyConstraints"  # what Blender names the world's constraint collection


@dataclass(frozen=True)
class Glue:
    """Constraint empties linked into the world's constraint collection, waiting for their constraints: Blender
    gives an object there its constraint only in a depsgraph update, which the caller runs (one for every glue
    of a shatter: each update after a link rebuilds relations through every object of the file)."""

    empties: list[bpy.types.Object]
    ends: list[tuple[bpy.types.Object, bpy.types.Object]]
    threshold: float

    def fix(self) -> None:
        """Make each constraint, given by an update since `link_glue`, a breakable Fixed one between its pieces."""
        for empty, (first, second) in zip(self.empties, self.ends):
            constraint = empty.rigid_body_constraint
            assert constraint is not None, "Glue.fix before an update"
            constraint.type = "FIXED"
            constraint.object1, constraint.object2 = first, second
            constraint.use_breaking = True
            constraint.breaking_threshold = self.threshold


def link_glue(
    scene: bpy.types.Scene,
    pieces: list[bpy.types.Object],
    pairs: list[tuple[int, int]],
    threshold: float,
    collection_name: str,
) -> Glue:
    """An empty for a Fixed constraint breaking at `threshold` (Blender's impulse units) for each (a, b) index pair
    of `pieces`, in `collection_name` and the world's constraint collection; `Glue.fix` after the next update
    makes the constraints. The scene needs a rigid body world."""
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
    ends = [(pieces[a], pieces[b]) for a, b in pairs]
    for first, second in ends:
        empty = bpy.data.objects.new(f"Glue {first.name} {second.name}", None)
        empty.empty_display_size = 0.05
        empty.location = (first.matrix_world.translation + second.matrix_world.translation) / 2
        empty[GLUE_KEY] = True
        collection.objects.link(empty)
        world.constraints.objects.link(empty)
        made.append(empty)
    return Glue(made, ends, threshold)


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
