"""Blade mode's shortcut, in the add-on keymap so artists can change it in Preferences."""

from __future__ import annotations

import bpy

# Ctrl Shift B: free in Object Mode in the default keymap (Edit Mode uses it for vertex bevel).
SHORTCUT = {"type": "B", "value": "PRESS", "ctrl": True, "shift": True}

_items: list[tuple[bpy.types.KeyMap, bpy.types.KeyMapItem]] = []


def register() -> None:
    keyconfig = bpy.context.window_manager.keyconfigs.addon
    if keyconfig is None:  # background mode has no add-on keyconfig
        return
    keymap = keyconfig.keymaps.new(name="Object Mode", space_type="EMPTY")
    item = keymap.keymap_items.new("blade.mode", **SHORTCUT)
    _items.append((keymap, item))


def unregister() -> None:
    for keymap, item in _items:
        keymap.keymap_items.remove(item)
    _items.clear()
