"""Every difference between Blender 4.2 and 5.x that the add-on meets, in one place."""

from __future__ import annotations

import bpy
from bpy_extras import anim_utils

# Blender 4.4 made actions layered, with slots: an F-curve lives in the channelbag of the ID's slot.
SLOTTED_ACTIONS = bpy.app.version >= (4, 4, 0)


def action_fcurves(anim: bpy.types.AnimData):
    """The F-curves that animate `anim`'s ID (None when its action has no slot for it)."""
    if not SLOTTED_ACTIONS:
        return anim.action.fcurves
    if anim.action_slot is None:
        return None
    bag = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)
    return None if bag is None else bag.fcurves


def new_fcurve(anim: bpy.types.AnimData, id_data: bpy.types.ID, data_path: str, index: int) -> bpy.types.FCurve:
    """A new F-curve for `data_path[index]` in `anim`'s action."""
    if SLOTTED_ACTIONS:
        return anim.action.fcurve_ensure_for_datablock(id_data, data_path, index=index)
    return anim.action.fcurves.new(data_path, index=index)


def assign_action(anim: bpy.types.AnimData, action: bpy.types.Action) -> None:
    """Give `anim` the action `action`, in the same slot as before when there are slots."""
    slot_identifier = anim.action_slot.identifier if SLOTTED_ACTIONS and anim.action_slot else None
    anim.action = action
    if slot_identifier is not None:
        anim.action_slot = action.slots[slot_identifier]
