"""Fragment objects: where they go, what they are called, what they remember."""

from __future__ import annotations

import bpy

from . import mesh_io
from .core import MeshData

# Custom properties that record a fragment's lineage.
ROOT_KEY = "blade_slice_root"  # the object the first cut started from
SOURCE_KEY = "blade_slice_source"  # the object this fragment was cut from
CUTS_KEY = "blade_slice_cuts"  # how many cuts made this fragment


def fragment_name(source: bpy.types.Object) -> str:
    """Fragments are named after the original object; Blender numbers them."""
    return f"{source.get(ROOT_KEY, source.name)}_fragment"


def fragment_materials(source_materials: list, cap_material: bpy.types.Material, cap_index: int) -> list:
    """The source's material slots, with the cap material at `cap_index`."""
    materials = list(source_materials) or [None]
    if cap_index >= len(materials):
        materials.append(cap_material)
    return materials


def create_fragment(source: bpy.types.Object, mesh: bpy.types.Mesh, data: MeshData,
                    matrix_world, parented: bool, collections=None) -> bpy.types.Object:
    """A new object for one half, beside the source: its collections (or `collections`), its world placement."""
    fragment = bpy.data.objects.new(mesh.name, mesh)
    try:
        for collection in collections or source.users_collection:
            collection.objects.link(fragment)
        _copy_object_level_materials(source, fragment)
        if parented and source.parent is not None:
            fragment.parent = source.parent
            fragment.parent_type = source.parent_type
            fragment.parent_bone = source.parent_bone
        fragment.matrix_world = matrix_world
        fragment[ROOT_KEY] = source.get(ROOT_KEY, source.name)
        fragment[SOURCE_KEY] = source.name
        fragment[CUTS_KEY] = int(source.get(CUTS_KEY, 0)) + 1
        mesh_io.apply_vertex_groups(fragment, data)  # groups live on the object, so after it exists
        fragment.display_type = source.display_type
        fragment.visible_camera = source.visible_camera
        fragment.visible_shadow = source.visible_shadow
    except Exception:
        remove_object(fragment)
        raise
    return fragment


def _copy_object_level_materials(source: bpy.types.Object, fragment: bpy.types.Object) -> None:
    """Slots linked to the object (not the mesh) keep their link and material."""
    for slot, new_slot in zip(source.material_slots, fragment.material_slots):
        if slot.link == "OBJECT":
            new_slot.link = "OBJECT"
            new_slot.material = slot.material


def remove_object(obj: bpy.types.Object) -> None:
    """Remove an object and, if nothing else uses it, its mesh."""
    mesh = obj.data if obj.type == "MESH" else None
    bpy.data.objects.remove(obj, do_unlink=True)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)
    # Until the view layer updates, its object list still holds a None where the object was.
    bpy.context.view_layer.update()


def retire_source(source: bpy.types.Object, keep: bool, context) -> None:
    """Remove the source, or hide it when the artist keeps it (its data is never changed)."""
    if source.mode == "EDIT":
        with context.temp_override(active_object=source, object=source, selected_objects=[source]):
            bpy.ops.object.mode_set(mode="OBJECT")
    if keep:
        source.hide_set(True)
        source.hide_render = True
        return
    remove_object(source)

