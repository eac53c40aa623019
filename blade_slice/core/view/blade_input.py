"""What blade mode does with the artist's input, apart from Blender's events and drawing.

Two ways to cut, as in the game: drag a free line, or aim a fixed-angle blade
that turns with the mouse wheel (or keys) about the cursor and cut with a
click. The state here turns presses, moves, releases and turns into strokes
(pairs of region pixels); the modal operator turns strokes into cuts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .view_plane import MIN_STROKE_PIXELS

TURN_STEP = math.radians(15.0)


@dataclass
class BladeInput:
    """Stroke state of one blade-mode session, in region pixels (origin bottom left)."""

    region_width: float
    region_height: float
    angle: float = 0.0  # the fixed blade's direction on screen, counter-clockwise from +x
    cursor: tuple[float, float] = (0.0, 0.0)
    drag_start: tuple[float, float] | None = None

    @property
    def dragging(self) -> bool:
        return self.drag_start is not None

    def move(self, x: float, y: float) -> None:
        self.cursor = (float(x), float(y))

    def press(self, x: float, y: float) -> None:
        self.move(x, y)
        self.drag_start = self.cursor

    def release(self, x: float, y: float) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The stroke to cut along: the dragged line, or for a click the fixed blade through it."""
        self.move(x, y)
        start, self.drag_start = self.drag_start, None
        if start is None:
            return None
        if math.dist(start, self.cursor) >= MIN_STROKE_PIXELS:
            return start, self.cursor
        return self.fixed_blade()

    def cancel_drag(self) -> None:
        self.drag_start = None

    def turn(self, steps: int) -> None:
        """Turn the fixed blade by whole steps; it points the same way every half turn."""
        angle = (self.angle + steps * TURN_STEP) % math.pi
        # A turn back to 0 can land a rounding error below it, which % rounds up to pi.
        self.angle = 0.0 if angle == math.pi else angle

    def fixed_blade(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The fixed blade through the cursor, long enough to cross the whole region."""
        reach = math.hypot(self.region_width, self.region_height)
        dx, dy = reach * math.cos(self.angle), reach * math.sin(self.angle)
        x, y = self.cursor
        return (x - dx, y - dy), (x + dx, y + dy)

    def preview(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The line to draw now: the drag in progress, else the aimed fixed blade."""
        if self.drag_start is not None:
            return self.drag_start, self.cursor
        return self.fixed_blade()
