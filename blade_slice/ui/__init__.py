"""Operators, blade mode, panels, keymap and preferences."""
