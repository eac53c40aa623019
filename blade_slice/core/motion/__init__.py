"""Launch and flight maths, slow-motion ramps."""
