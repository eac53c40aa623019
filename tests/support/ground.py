"""A passive ground slab for scenes that simulate: its top at z = 0, `width` metres across."""

from __future__ import annotations

import bpy


def passive_ground(world: bpy.types.RigidBodyWorld, width: float) -> bpy.types.Object:
    """A 1 m thick box whose top is at z = 0, a passive body of `world` (a plane's box shape has no thickness)."""
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, -0.5))
    ground = bpy.context.object
    ground.name, ground.scale = "Ground", (width, width, 1)
    ground.hide_select = True
    world.collection.objects.link(ground)
    ground.rigid_body.type = "PASSIVE"
    ground.rigid_body.collision_shape = "BOX"
    return ground
