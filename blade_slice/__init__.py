"""blade_slice: Metal Gear Rising's blade mode in Blender's 3D viewport.

`blade_slice.core` is the slicing engine on numpy arrays and needs no Blender;
everything else here is the Blender side. Importing this package does not
import bpy, so the core stays usable anywhere; the Blender names below load
on first use:

    >>> import blade_slice
    >>> upper, lower = blade_slice.slice_object(obj, (0, 0, 0), (0, 0, 1))
    >>> blade_slice.add_slice_listener(lambda source, upper, lower, co, no: ...)
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

# Blender modules in registration order (unregistered in reverse).
_BLENDER_MODULES = (
    "ui.preferences",
    "physics.collision_shapes",
    "physics.motion_record",
    "physics.live_run",
    "physics.slow_motion",
    "ui.operators",
    "cut.shatter",
    "ui.blade_mode",
    "ui.panels",
    "ui.live_run_panel",
    "ui.keymap",
    "pipeline.cli_command",
)

# Public names and the module that defines each.
_PUBLIC = {
    "slice_object": "cut.slicing",
    "shatter_object": "cut.shatter",
    "shatter_objects": "cut.shatter",
    "FractureOptions": "core.fracture.fracture",
    "OutputOptions": "cut.shatter",
    "cut_along_stroke": "ui.blade_mode",
    "blade_stay": "ui.blade_mode",
    "SliceError": "cut.errors",
    "SliceOptions": "cut.slicing",
    "add_slice_listener": "cut.events",
    "remove_slice_listener": "cut.events",
}

__all__ = ["register", "unregister", *_PUBLIC]


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        return getattr(importlib.import_module(f".{_PUBLIC[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _modules() -> list[ModuleType]:
    return [importlib.import_module(f".{name}", __name__) for name in _BLENDER_MODULES]


def register() -> None:
    for module in _modules():
        module.register()


def unregister() -> None:
    for module in reversed(_modules()):
        module.unregister()
    importlib.import_module(".cut.events", __name__).clear_slice_listeners()
