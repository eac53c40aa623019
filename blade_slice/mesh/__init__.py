"""Blender meshes in and out of the core's arrays."""
