"""`blade.mode`: the modal blade in the 3D viewport.

The operator is a thin shell: events go to a `BladeSession`, which keeps the
pure stroke state (`core.blade_input`), turns strokes into planes
(`core.view_plane`), finds what they hit (`core.hit_test`) and cuts it. Tests
drive a session, or the operator's `modal`, headless with synthetic events.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import blade_draw, slow_motion
from .core.blade_input import BladeInput
from .core.hit_test import candidate_mask, confirm_hit, world_bound_boxes
from .core.view_plane import StrokeTooShortError, stroke_wedge
from .operators import SliceSettings, cut_objects
from .slicing import SLICEABLE_TYPES

HELP_TEXT = (
    "Blade Mode: drag LMB to cut · click / Space: fixed blade · Wheel, Q/E: turn blade · "
    "Ctrl Wheel, MMB: navigate · Esc / RMB: leave"
)
# Events that keep navigating the view while the blade is out.
NAVIGATION_EVENTS = {
    "MIDDLEMOUSE", "TRACKPADPAN", "TRACKPADZOOM", "MOUSEROTATE", "MOUSESMARTZOOM",
    "NDOF_MOTION", "NDOF_BUTTON_FIT", "NUMPAD_0", "NUMPAD_1", "NUMPAD_3", "NUMPAD_7", "NUMPAD_5",
    "NUMPAD_PERIOD", "HOME",
}
TURN_KEYS = {"WHEELUPMOUSE": 1, "WHEELDOWNMOUSE": -1, "E": 1, "Q": -1, "RIGHT_ARROW": -1, "LEFT_ARROW": 1}
UNDO_MESSAGE = "Blade Cut"


def push_undo(message: str) -> None:
    """One undo step per cut, so the artist can step back through a blade session."""
    bpy.ops.ed.undo_push(message=message)


class BladeSession:
    """One stay in blade mode: its stroke state, what it changed, how many cuts it made."""

    def __init__(self, operator, context, area, region, region_3d):
        self.operator = operator
        self.area, self.region, self.region_3d = area, region, region_3d
        self.input = BladeInput(region.width, region.height)
        self.cuts = 0
        self.fragments_made = 0
        self.draw_handle = None
        self.started_playback = False
        scene = context.scene
        slow_motion.begin_slow_motion(scene)
        if slow_motion.settings(scene).start_playback and not context.screen.is_animation_playing:
            bpy.ops.screen.animation_play()
            self.started_playback = True
        self.draw_handle = blade_draw.add_handler(self)
        self._set_texts(context, HELP_TEXT)

    # -- events -----------------------------------------------------------------

    def handle(self, context, event) -> set[str]:
        """Act on one event; returns the modal's result set."""
        kind, value = event.type, event.value
        x, y = event.mouse_region_x, event.mouse_region_y
        if kind in {"ESC", "RIGHTMOUSE"} and value == "PRESS":
            if self.input.dragging:
                self.input.cancel_drag()
                self._redraw()
                return {"RUNNING_MODAL"}
            self.finish(context)
            return {"FINISHED"} if self.cuts else {"CANCELLED"}
        if kind in NAVIGATION_EVENTS or (kind in {"WHEELUPMOUSE", "WHEELDOWNMOUSE"} and event.ctrl):
            return {"PASS_THROUGH"}
        if kind == "MOUSEMOVE":
            self.input.move(x, y)
        elif kind == "LEFTMOUSE" and value == "PRESS":
            self.input.press(x, y)
        elif kind == "LEFTMOUSE" and value == "RELEASE":
            stroke = self.input.release(x, y)
            if stroke is not None:
                self.cut(context, *stroke)
        elif kind in TURN_KEYS and value == "PRESS":
            self.input.turn(TURN_KEYS[kind])
        elif kind in {"SPACE", "RET", "NUMPAD_ENTER"} and value == "PRESS":
            self.input.move(x, y)
            self.cut(context, *self.input.fixed_blade())
        self._redraw()
        return {"RUNNING_MODAL"}

    # -- cutting ------------------------------------------------------------------

    def cut(self, context, start, end) -> list:
        """Cut everything the stroke from `start` to `end` (region pixels) hits."""
        try:
            wedge = stroke_wedge(
                start, end, self.region.width, self.region.height,
                np.array(self.region_3d.perspective_matrix), self.region_3d.is_perspective,
                np.array(self.region_3d.view_matrix), depth_point=tuple(self.region_3d.view_location),
            )
        except StrokeTooShortError:
            return []
        targets = blade_targets(context, wedge)
        if not targets:
            return []
        made = cut_objects(self.operator, context, targets, tuple(wedge.plane.point), tuple(wedge.plane.normal))
        if made:
            self.cuts += 1
            self.fragments_made += len(made)
            push_undo(UNDO_MESSAGE)
        return made

    # -- leaving ------------------------------------------------------------------

    def finish(self, context) -> None:
        """Put back what blade mode changed: slow motion, playback, drawing, header."""
        blade_draw.remove_handler(self.draw_handle)
        self.draw_handle = None
        slow_motion.end_slow_motion(context.scene)
        if self.started_playback and context.screen.is_animation_playing:
            bpy.ops.screen.animation_cancel(restore_frame=False)
        self._set_texts(context, None)
        self._redraw()

    def _set_texts(self, context, text) -> None:
        if self.area is not None:
            self.area.header_text_set(text)
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def _redraw(self) -> None:
        if self.area is not None:
            self.area.tag_redraw()


def blade_targets(context, wedge) -> list:
    """Visible, selectable objects with geometry that the blade's wedge cuts.

    World bounding boxes reject most objects in one vectorized test; the
    rest are confirmed against their evaluated mesh.
    """
    candidates = [obj for obj in context.visible_objects
                  if obj.type in SLICEABLE_TYPES and not obj.hide_select and obj.library is None]
    if not candidates:
        return []
    boxes = world_bound_boxes(
        np.array([[tuple(c) for c in obj.bound_box] for obj in candidates], dtype=np.float64),
        np.array([np.array(obj.matrix_world) for obj in candidates], dtype=np.float64),
    )
    hit = candidate_mask(wedge, boxes)
    depsgraph = context.evaluated_depsgraph_get()
    return [obj for obj, in_box in zip(candidates, hit) if in_box and _mesh_hit(obj, wedge, depsgraph)]


def _mesh_hit(obj, wedge, depsgraph) -> bool:
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        positions = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", positions)
        corner_verts = np.empty(len(mesh.loops), dtype=np.int32)
        mesh.loops.foreach_get("vertex_index", corner_verts)
        starts = np.empty(len(mesh.polygons), dtype=np.int32)
        mesh.polygons.foreach_get("loop_start", starts)
    finally:
        evaluated.to_mesh_clear()
    offsets = np.append(starts, len(corner_verts))
    return confirm_hit(wedge, positions.reshape(-1, 3), corner_verts, offsets, np.array(obj.matrix_world))


class BLADE_OT_mode(SliceSettings, bpy.types.Operator):
    """Draw the blade across the view to cut everything it crosses; time slows while the blade is out"""

    bl_idname = "blade.mode"
    bl_label = "Blade Mode"
    bl_options = {"REGISTER", "UNDO", "BLOCKING"}

    @classmethod
    def poll(cls, context):
        if context.area is None or context.area.type != "VIEW_3D":
            cls.poll_message_set("Blade mode runs in a 3D viewport")
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Blade mode works in Object Mode")
            return False
        return True

    def invoke(self, context, event):
        region = context.region
        region_3d = context.space_data.region_3d if context.space_data else None
        if region is None or region.type != "WINDOW" or region_3d is None:
            self.report({"ERROR"}, "Blade mode needs the 3D viewport's main region")
            return {"CANCELLED"}
        self._session = BladeSession(self, context, context.area, region, region_3d)
        self._session.input.move(event.mouse_region_x, event.mouse_region_y)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        return self._session.handle(context, event)

    def execute(self, context):
        # Without a window (background mode, a script) there is no blade to draw.
        self.report({"ERROR"}, "Blade mode is interactive; use bpy.ops.blade.slice to cut from a script")
        return {"CANCELLED"}


classes = (BLADE_OT_mode,)
register, unregister = bpy.utils.register_classes_factory(classes)
