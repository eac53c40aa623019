"""The cut pipeline on Blender objects: fragments, cap material, events, errors."""
