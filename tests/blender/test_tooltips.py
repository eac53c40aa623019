"""Every property an artist can see has a tooltip: operators, settings and preferences, each enum item too.

The classes are found the way Blender finds them: every registered class whose module is in the add-on.
"""

from __future__ import annotations

import pytest

bpy = pytest.importorskip("bpy")

pytestmark = pytest.mark.usefixtures("registered_addon")

BASES = (bpy.types.Operator, bpy.types.PropertyGroup, bpy.types.AddonPreferences)


def addon_classes() -> list[type]:
    found, pending = [], list(BASES)
    while pending:
        cls = pending.pop()
        pending += cls.__subclasses__()
        if cls.__module__.startswith("blade_slice.") and getattr(cls, "is_registered", False):
            found.append(cls)
    return found


def properties(cls: type) -> list:
    """The properties the class adds: an operator's settings, a property group's or preferences' own."""
    if issubclass(cls, bpy.types.Operator):
        module, name = cls.bl_idname.split(".")
        settings = getattr(getattr(bpy.ops, module), name).get_rna_type().properties
        return [prop for prop in settings if prop.identifier != "rna_type"]
    inherited = {prop.identifier for prop in cls.bl_rna.base.properties}
    return [prop for prop in cls.bl_rna.properties if prop.identifier not in inherited]


def test_the_addon_registers_classes_with_properties():
    names = {cls.__name__ for cls in addon_classes()}
    assert {"BLADE_OT_slice", "BLADE_OT_shatter", "BLADE_OT_mode", "BladeSlowMotionProps"} <= names
    assert sum(len(properties(cls)) for cls in addon_classes()) > 30


def test_every_property_has_a_tooltip():
    missing = [
        f"{cls.__name__}.{prop.identifier}"
        for cls in addon_classes()
        for prop in properties(cls)
        if not prop.description.strip()
    ]
    assert not missing, f"no description for {missing}"


def test_every_enum_item_has_a_tooltip():
    missing = [
        f"{cls.__name__}.{prop.identifier}.{item.identifier}"
        for cls in addon_classes()
        for prop in properties(cls)
        if prop.type == "ENUM"
        for item in prop.enum_items
        if not item.description.strip()
    ]
    assert not missing, f"no description for {missing}"
