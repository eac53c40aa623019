"""Add-on preferences: the defaults an artist sets once."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import bpy
from bpy.props import BoolProperty, FloatProperty

# The add-on's module name: Blender loads the repository root as the extension
# (bl_ext.<repo>.blade_slice), and the blade_slice package, whose ui/ this is, is inside it.
_PACKAGE = __package__.rpartition(".")[0]
ADDON_ID = _PACKAGE.rpartition(".")[0] if _PACKAGE.startswith("bl_ext.") else _PACKAGE

DEFAULT_DENSITY = 1000.0  # kg/m^3, water: a plausible weight for props of unknown material
DEFAULT_SEPARATION_SPEED = 4.0  # m/s: the two sides' relative speed along the cut's normal


def separation_speed_property() -> Any:
    """The Separation Speed setting, as the preferences and the cutting operators declare it.

    (A deferred property, which fake-bpy-module types as None.)
    """
    return FloatProperty(
        name="Separation Speed",
        description=(
            "Speed at which the two sides of a cut move apart along its normal. It is an equal and opposite "
            "push: each side's share is inversely proportional to its mass, so the pieces' momentum is kept"
        ),
        default=DEFAULT_SEPARATION_SPEED,
        min=0.0,
        soft_max=50.0,
        unit="VELOCITY",
    )


class BladeSlicePreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    density: FloatProperty(
        name="Density",
        description="Mass per volume of fragments whose source had no rigid body (kg/m³)",
        default=DEFAULT_DENSITY,
        min=0.001,
        soft_max=20000.0,
    )
    separation_speed: separation_speed_property()
    cut_passive_bodies: BoolProperty(
        name="Blade Cuts Passive Bodies",
        description="Blade mode also cuts passive rigid bodies; off, the blade passes over the ground and walls",
        default=False,
    )

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "density")
        layout.prop(self, "separation_speed")
        layout.prop(self, "cut_passive_bodies")
        layout.label(text="Blade mode's shortcut is under Keymap > 3D View > Object Mode", icon="INFO")


class _Defaults:
    density = DEFAULT_DENSITY
    separation_speed = DEFAULT_SEPARATION_SPEED
    cut_passive_bodies = False


def get_preferences(context: bpy.types.Context | None = None) -> BladeSlicePreferences | _Defaults:
    """The add-on's preferences, or the defaults when it runs as a plain module (tests, scripts)."""
    preferences = (context or bpy.context).preferences
    addon = None if preferences is None else preferences.addons.get(ADDON_ID)
    if addon is None or addon.preferences is None:
        return _Defaults()
    return cast(BladeSlicePreferences, addon.preferences)  # Blender made it of the class registered as ADDON_ID


classes = (BladeSlicePreferences,)
register: Callable[[], None]
unregister: Callable[[], None]
# fake-bpy-module has the factory return None, not the two functions.
register, unregister = bpy.utils.register_classes_factory(classes)  # type: ignore[misc]
