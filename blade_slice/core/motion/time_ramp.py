"""Easing of a value from one level to another over a number of frames.

Slow motion eases the rigid body world's time scale with these values, one per
frame, so the simulation neither jolts into slow motion nor out of it.
"""

from __future__ import annotations

import math


def smoothstep(x: float) -> float:
    """3x^2 - 2x^3 on [0, 1], clamped outside: zero slope at both ends."""
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def ramp_value(start: float, goal: float, frames: int, elapsed: float) -> float:
    """The value `elapsed` frames into a ramp from `start` to `goal` lasting `frames`.

    Before the ramp (elapsed <= 0) it is `start`, from `frames` on it is `goal`.
    """
    _check_ramp(start, goal, frames)
    return start + (goal - start) * smoothstep(elapsed / frames)


def ramp_values(start: float, goal: float, frames: int) -> list[float]:
    """The values at elapsed frames 0, 1, ..., `frames`: first `start`, last `goal`."""
    _check_ramp(start, goal, frames)
    values = [ramp_value(start, goal, frames, k) for k in range(frames + 1)]
    values[-1] = goal  # exact, whatever the rounding on the way
    return values


def _check_ramp(start: float, goal: float, frames: int) -> None:
    if not (math.isfinite(start) and math.isfinite(goal)):
        raise ValueError(f"ramp ends must be finite numbers, got {start!r} and {goal!r}")
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise ValueError(f"a ramp lasts a whole number of frames >= 1, got {frames!r}")
