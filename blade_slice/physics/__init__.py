"""Rigid bodies, collision shapes, the hand-off and slow motion."""
