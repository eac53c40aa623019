"""Blender loads the repo root (it holds blender_manifest.toml) as the extension; the add-on is blade_slice/."""

from .blade_slice import register, unregister

__all__ = ["register", "unregister"]
