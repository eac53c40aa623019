"""Every difference between Blender 4.2 and 5.x that the add-on meets, in one place."""

from __future__ import annotations

import functools
import os
import sys
from typing import Any, cast

import bpy
import numpy as np
from bpy_extras import anim_utils

# Blender 4.4 made actions layered, with slots: an F-curve lives in the channelbag of the ID's slot.
# What needs slots stands under an `if` on this name alone: the type check against 4.2's API skips it.
SLOTTED_ACTIONS = bpy.app.version >= (4, 4, 0)


def _legacy(action: bpy.types.Action) -> Any:
    """An action as Blender before 4.4 has it, with its own `fcurves` (not in the 5.0 API's types)."""
    return cast(Any, action)


def action_fcurves(anim: bpy.types.AnimData) -> Any:
    """The F-curves that animate `anim`'s ID (None when it has no action, or its action no slot for it)."""
    action = anim.action
    if action is None:
        return None
    if not SLOTTED_ACTIONS:
        return _legacy(action).fcurves
    if anim.action_slot is None:
        return None
    bag: Any = anim_utils.action_get_channelbag_for_slot(action, anim.action_slot)
    return None if bag is None else bag.fcurves


def new_fcurve(anim: bpy.types.AnimData, id_data: bpy.types.ID, data_path: str, index: int) -> bpy.types.FCurve:
    """A new F-curve for `data_path[index]` in `anim`'s action (which it must have)."""
    action = anim.action
    assert action is not None
    if SLOTTED_ACTIONS:
        return action.fcurve_ensure_for_datablock(id_data, data_path, index=index)
    return _legacy(action).fcurves.new(data_path, index=index)


def assign_action(anim: bpy.types.AnimData, action: bpy.types.Action) -> None:
    """Give `anim` the action `action`, in the same slot as before when there are slots."""
    if not SLOTTED_ACTIONS:
        anim.action = action
        return
    slot_identifier = anim.action_slot.identifier if anim.action_slot else None
    anim.action = action
    if slot_identifier is not None:
        anim.action_slot = action.slots[slot_identifier]


def share_action(target: bpy.types.AnimData, source: bpy.types.AnimData) -> None:
    """Animate `target` with `source`'s action, through the same slot when there are slots."""
    target.action = source.action
    if SLOTTED_ACTIONS:
        if source.action is not None:
            target.action_slot = source.action_slot


def enable_material_nodes(material: bpy.types.Material) -> None:
    """Give `material` its node tree: `use_nodes` switches it on before 5.0; from 5.0 it is always on (and
    the switch deprecated)."""
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True


# 4.2 keeps seams in an internal (".") attribute, which is user data and not editor state.
INTERNAL_SEAM_ATTRIBUTE = ".uv_seam"


@functools.cache
def seam_attribute_name() -> str:
    """What this Blender calls the seam attribute: ".uv_seam" in 4.2, "uv_seam" in 5.0."""
    probe = bpy.data.meshes.new("blade_slice seam probe")
    try:
        probe.vertices.add(2)
        probe.edges.add(1)
        probe.edges[0].use_seam = True
        return next(attribute.name for attribute in probe.attributes if attribute.name.lstrip(".") == "uv_seam")
    finally:
        bpy.data.meshes.remove(probe)


# 5.0 stores custom normals as this CORNER attribute (encoded INT16_2D, or FLOAT_VECTOR "free" normals);
# 4.2 keeps them in a layer that is not an attribute.
CUSTOM_NORMAL_ATTRIBUTE = "custom_normal"


def set_custom_normals(mesh: bpy.types.Mesh, normals: np.ndarray) -> None:
    """Give `mesh` the custom normals `normals` ((corners, 3) float32)."""
    # Free normals (5.0) take milliseconds to write; Blender versions that do not
    # know them (4.2) ignore the attribute, so fall back to the encoded kind.
    free: Any = mesh.attributes.new(CUSTOM_NORMAL_ATTRIBUTE, "FLOAT_VECTOR", "CORNER")
    free.data.foreach_set("vector", np.ascontiguousarray(normals, np.float32).reshape(-1))
    if not mesh.has_custom_normals:
        mesh.attributes.remove(free)
        mesh.normals_split_custom_set(normals)


# bpy 4.2, as a Python module, now and then crashes while the interpreter shuts down after a session that
# loaded files and importers (or after an interrupted exporter): exit code -11 once the work was done. 5.0
# does not.
TEARDOWN_CRASHES = bpy.app.version < (5, 0, 0)


def leave_without_teardown(code: int) -> None:
    """End the process now with `code`, skipping the interpreter's teardown (and its crash on 4.2)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
