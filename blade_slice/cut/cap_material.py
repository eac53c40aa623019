"""The material that cap faces get unless the artist picks another."""

from __future__ import annotations

import bpy

from .. import compat

CAP_MATERIAL_NAME = "Blade Cap"
# Found by this tag, not by name, so an artist may rename it and it is still reused.
CAP_TAG = "blade_slice_cap"
CAP_COLOR = (0.8, 0.12, 0.08, 1.0)


def default_cap_material() -> bpy.types.Material:
    """The shared "Blade Cap" material, made the first time it is needed."""
    material = existing_cap_material()
    if material is not None:
        return material
    material = bpy.data.materials.new(CAP_MATERIAL_NAME)
    material[CAP_TAG] = True
    material.diffuse_color = CAP_COLOR  # what Workbench and the solid view show
    compat.enable_material_nodes(material)
    principled = material.node_tree.nodes.get("Principled BSDF") if material.node_tree else None
    if principled is not None:
        principled.inputs["Base Color"].default_value = CAP_COLOR
        principled.inputs["Roughness"].default_value = 0.35
    return material


def existing_cap_material() -> bpy.types.Material | None:
    """The shared cap material if it was made already, else None (looking must not make it)."""
    for material in bpy.data.materials:
        if material.get(CAP_TAG) and material.library is None:
            return material
    return None


def cap_slot_index(materials: list[bpy.types.Material | None], cap_material: bpy.types.Material | None) -> int:
    """Where the cap material goes in a fragment's slots: its existing slot, so re-cutting adds none, or a new one
    (also for None, a shared material not made yet)."""
    for index, material in enumerate(materials):
        if cap_material is not None and material == cap_material:
            return index
    # With no slots every face uses index 0: keep that for the old faces.
    return max(len(materials), 1)
