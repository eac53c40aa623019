"""Blade mode's shortcut, in the add-on keymap so artists can change it in Preferences."""

from __future__ import annotations

from typing import Any

import bpy

# Ctrl Shift B: free in Object Mode in the default keymap (Edit Mode uses it for vertex bevel).
SHORTCUT: dict[str, Any] = {"type": "B", "value": "PRESS", "ctrl": True, "shift": True}

_items: list[tuple[bpy.types.KeyMap, bpy.types.KeyMapItem]] = []


def register() -> None:
    window_manager = bpy.context.window_manager
    keyconfig = window_manager.keyconfigs.addon if window_manager else None
    if keyconfig is None:  # background mode has no add-on keyconfig
        return
    keymap = keyconfig.keymaps.new(name="Object Mode", space_type="EMPTY")
    item = keymap.keymap_items.new("blade.mode", **SHORTCUT)
    _items.append((keymap, item))


def unregister() -> None:
    for keymap, item in _items:
        keymap.keymap_items.remove(item)
    _items.clear()
