"""Drawing the blade line in the viewport: a thin shell over the session's preview."""

from __future__ import annotations

from typing import Any, Protocol

import bpy

from ..core.view.blade_input import BladeInput

BLADE_COLOR = (0.35, 0.85, 1.0, 0.9)
BLADE_WIDTH = 2.5
Point = tuple[float, float, float]


class DrawnSession(Protocol):
    """What the drawing reads of a blade mode session: its viewport and its stroke."""

    @property
    def area(self) -> bpy.types.Area | None: ...

    @property
    def input(self) -> BladeInput: ...


def add_handler(session: DrawnSession) -> Any:
    """Draw `session.input.preview()` in the viewport until `remove_handler`."""
    return bpy.types.SpaceView3D.draw_handler_add(_draw, (session,), "WINDOW", "POST_PIXEL")


def remove_handler(handle: Any) -> None:
    if handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")


def blade_line(session: DrawnSession, area: bpy.types.Area | None) -> tuple[tuple[Point, Point], float] | None:
    """The line to draw in `area`: ((x, y, 0) start, end) region pixels and a width, or None.

    The handler runs for every 3D viewport; the blade belongs to the session's one.
    """
    if area != session.area:
        return None
    start, end = session.input.preview()
    width = BLADE_WIDTH * (3.0 if session.input.dragging else 1.0) / 2.0
    return ((*start, 0.0), (*end, 0.0)), width


def _draw(session: DrawnSession) -> None:
    import gpu  # drawing exists only with a window; background mode never calls this
    from gpu_extras.batch import batch_for_shader

    line = blade_line(session, bpy.context.area)
    if line is None:
        return
    points, width = line
    shader: Any = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")  # 4.2's API types say None
    batch = batch_for_shader(shader, "LINES", {"pos": points})
    gpu.state.blend_set("ALPHA")
    viewport: Any = gpu.state.viewport_get()  # (x, y, width, height); the API's types say None
    shader.uniform_float("viewportSize", viewport[2:])
    shader.uniform_float("lineWidth", width)
    shader.uniform_float("color", BLADE_COLOR)
    batch.draw(shader)
    gpu.state.blend_set("NONE")
