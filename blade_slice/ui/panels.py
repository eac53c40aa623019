"""Where artists find blade_slice: the Object menu and the sidebar's Blade tab."""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import bpy
from bpy.props import BoolProperty

from ..cut.fragments import UNCUTTABLE_PROPERTY, uncuttable_reason
from ..physics import slow_motion
from .operators import SliceProps
from .preferences import get_preferences

# The same flag on objects and on collections (which protects everything inside them).
UNCUTTABLE_DESCRIPTIONS = {
    bpy.types.Object: "The blade, Slice and Shatter leave this object alone",
    bpy.types.Collection: "The blade, Slice and Shatter leave the objects in this collection alone",
}


class BladeSidebar(bpy.types.Panel):
    """A panel of the sidebar's Blade tab (not registered itself)."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Blade"


class BladeSubpanel(BladeSidebar):
    """A panel inside the Blade tab's own."""

    bl_parent_id = "VIEW3D_PT_blade"


def layout_of(ui: bpy.types.Panel | bpy.types.Menu) -> bpy.types.UILayout:
    """The layout `ui` draws into: Blender gives one to every draw (the API's types allow None)."""
    return cast(bpy.types.UILayout, ui.layout)


def draw_blade_operators(layout: bpy.types.UILayout) -> None:
    # From the sidebar or a menu, the operators must still run in the viewport's main region.
    layout.operator_context = "INVOKE_REGION_WIN"
    layout.operator("blade.mode", icon="SCULPTMODE_HLT")
    layout.operator("blade.slice", text="Slice at 3D Cursor")
    layout.operator("blade.shatter", text="Shatter…")


class VIEW3D_MT_blade(bpy.types.Menu):
    bl_label = "Blade"
    bl_idname = "VIEW3D_MT_blade"

    def draw(self, context: bpy.types.Context) -> None:
        draw_blade_operators(layout_of(self))


class VIEW3D_PT_blade(BladeSidebar):
    bl_label = "Blade"

    def draw(self, context: bpy.types.Context) -> None:
        draw_blade_operators(layout_of(self))


class VIEW3D_PT_blade_protection(BladeSubpanel):
    """Marks that keep the blade off an object or a whole collection (the ground, walls, the hero)."""

    bl_label = "Protection"

    def draw(self, context: bpy.types.Context) -> None:
        layout = layout_of(self)
        obj = context.object
        if obj is not None:
            layout.prop(obj, UNCUTTABLE_PROPERTY, text=f"Uncuttable: {obj.name}")
            reason = uncuttable_reason(obj)
            if reason and not getattr(obj, UNCUTTABLE_PROPERTY):
                layout.label(text=reason, icon="LOCKED")
        collection, scene = context.collection, context.scene
        if collection is not None and scene is not None and collection != scene.collection:
            layout.prop(collection, UNCUTTABLE_PROPERTY, text=f"Uncuttable: {collection.name}")
        preferences = get_preferences(context)
        if isinstance(preferences, bpy.types.AddonPreferences):
            layout.prop(preferences, "cut_passive_bodies")


class VIEW3D_PT_blade_slow_motion(BladeSubpanel):
    bl_label = "Slow Motion"

    def draw_header(self, context: bpy.types.Context) -> None:
        if context.scene is not None:
            layout_of(self).prop(slow_motion.settings(context.scene), "enabled", text="")

    def draw(self, context: bpy.types.Context) -> None:
        if context.scene is None:
            return
        settings = slow_motion.settings(context.scene)
        layout = layout_of(self)
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.active = settings.enabled
        layout.prop(settings, "target_scale")
        layout.prop(settings, "ramp_frames")
        layout.prop(settings, "start_playback")


class VIEW3D_PT_blade_cut(BladeSubpanel):
    """Blade mode has no redo panel (its cuts are undo steps of their own): its cut settings live here."""

    bl_label = "Blade Mode Cuts"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context: bpy.types.Context) -> None:
        window_manager = context.window_manager
        settings = None if window_manager is None else window_manager.operator_properties_last("blade.mode")
        if settings is not None:
            # The properties blade mode last ran with, which SliceProps declares and draws.
            SliceProps.draw_slice_settings(cast(SliceProps, settings), layout_of(self))


def draw_object_menu(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    layout_of(self).separator()
    layout_of(self).menu(VIEW3D_MT_blade.bl_idname)


classes = (
    VIEW3D_MT_blade,
    VIEW3D_PT_blade,
    VIEW3D_PT_blade_protection,
    VIEW3D_PT_blade_slow_motion,
    VIEW3D_PT_blade_cut,
)
_register_classes: Callable[[], None]
_unregister_classes: Callable[[], None]
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)  # type: ignore[misc]


def register() -> None:
    for owner, description in UNCUTTABLE_DESCRIPTIONS.items():
        setattr(
            owner,
            UNCUTTABLE_PROPERTY,
            BoolProperty(name="Uncuttable", description=description, override={"LIBRARY_OVERRIDABLE"}),
        )
    _register_classes()
    bpy.types.VIEW3D_MT_object.append(draw_object_menu)


def unregister() -> None:
    bpy.types.VIEW3D_MT_object.remove(draw_object_menu)
    _unregister_classes()
    for owner in UNCUTTABLE_DESCRIPTIONS:
        delattr(owner, UNCUTTABLE_PROPERTY)
