"""`blade.mode`: the modal blade in the 3D viewport.

The operator is a thin shell: events go to a `BladeSession`, which keeps the
pure stroke state (`core.blade_input`), turns strokes into planes
(`core.view_plane`), finds what they hit (`core.hit_test`) and cuts it. Tests
drive a session, or the operator's `modal`, headless with synthetic events.
"""

from __future__ import annotations

import logging

import bpy
import numpy as np

from ..core.view.blade_input import BladeInput
from ..core.view.hit_test import candidate_mask, confirm_hit, world_bound_boxes
from ..core.view.view_plane import StrokeTooShortError, stroke_wedge
from ..cut import fragments
from ..cut.slicing import SliceError, SliceOptions
from ..mesh import mesh_io
from ..physics import handoff, rigid_bodies, slow_motion
from . import blade_draw
from .operators import SliceProps, cut_objects
from .preferences import get_preferences

log = logging.getLogger(__name__)

HELP_TEXT = (
    "Blade Mode: drag LMB to cut · click / Space: fixed blade · Wheel, Q/E: turn blade · "
    "Ctrl Wheel, MMB: navigate · Esc / RMB: leave"
)
# Events that keep navigating the view while the blade is out.
NAVIGATION_EVENTS = {
    "MIDDLEMOUSE",
    "TRACKPADPAN",
    "TRACKPADZOOM",
    "MOUSEROTATE",
    "MOUSESMARTZOOM",
    "NDOF_MOTION",
    "NDOF_BUTTON_FIT",
    "NUMPAD_0",
    "NUMPAD_1",
    "NUMPAD_3",
    "NUMPAD_7",
    "NUMPAD_5",
    "NUMPAD_PERIOD",
    "HOME",
}
TURN_KEYS = {"WHEELUPMOUSE": 1, "WHEELDOWNMOUSE": -1, "E": 1, "Q": -1, "RIGHT_ARROW": -1, "LEFT_ARROW": 1}
UNDO_MESSAGE = "Blade Cut"
HAND_OVER_SECONDS = 0.05  # simulation work per timer tick while the pieces are handed over


def runs_timers(context) -> bool:
    """Whether timer events will come (not in background mode, nor without a window)."""
    return not bpy.app.background and context.window is not None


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
        self.hand_over = None  # the re-run of the simulation once blade mode is left, while it lasts
        self.result = {"CANCELLED"}
        self.timer = None
        scene = context.scene
        state = slow_motion.settings(scene)
        if state.enabled and operator.physics:
            # Slow motion keys the world's time scale; the first cut would make the world too late.
            rigid_bodies.ensure_rigid_body_world(scene)
        slow_motion.begin_slow_motion(scene)
        if state.enabled and state.start_playback and not context.screen.is_animation_playing:
            bpy.ops.screen.animation_play()
            self.started_playback = True
        self.draw_handle = blade_draw.add_handler(self)
        self._set_texts(context, HELP_TEXT)

    # -- events -----------------------------------------------------------------

    def handle(self, context, event) -> set[str]:
        """Act on one event; returns the modal's result set."""
        kind, value = event.type, event.value
        x, y = event.mouse_region_x, event.mouse_region_y
        if self.hand_over is not None:
            return self._handing_over(context, kind, value)
        if kind in {"ESC", "RIGHTMOUSE"} and value == "PRESS":
            if self.input.dragging:
                self.input.cancel_drag()
                self._redraw()
                return {"RUNNING_MODAL"}
            return self.leave(context)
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
        """Cut everything the stroke from `start` to `end` (region pixels) hits; one undo step per cut."""
        try:
            options = self.operator.slice_options(context)
        except SliceError as error:
            self.operator.report({"ERROR"}, str(error))
            return []
        # Pieces stay in flight while blade mode is on and are handed to the simulation when it ends.
        made = cut_along_stroke(
            context, self.region, self.region_3d, start, end, options, self.operator.report, hand_over=False
        )
        if made:
            self.cuts += 1
            self.fragments_made += len(made)
            push_undo(UNDO_MESSAGE)
        return made

    # -- leaving ------------------------------------------------------------------

    def leave(self, context) -> set[str]:
        """Leave blade mode, then hand the pieces in flight to the simulation (on a timer when interactive)."""
        self.result = {"FINISHED"} if self.cuts else {"CANCELLED"}
        self.finish(context)
        scene = context.scene
        if not handoff.waiting(scene):
            return self.result
        try:
            _, note = handoff.hand_over(scene)
            self.hand_over = rigid_bodies.Resimulation(scene, scene.frame_current)
        except ValueError as error:
            self.operator.report({"ERROR"}, f"The cut pieces could not be handed to the simulation: {error}")
            return self.result
        if note:
            self.operator.report({"INFO"}, f"Note: {note}")
        if context.screen is not None and context.screen.is_animation_playing:
            bpy.ops.screen.animation_cancel(restore_frame=False)
        window_manager = context.window_manager
        window_manager.progress_begin(0, max(self.hand_over.total, 1))
        if not runs_timers(context):  # all at once
            self.hand_over.advance(on_frame=window_manager.progress_update)
            return self._end_hand_over(context)
        self.timer = window_manager.event_timer_add(0.01, window=context.window)
        self._show_hand_over_progress(context)
        return {"RUNNING_MODAL"}

    def _handing_over(self, context, kind: str, value: str) -> set[str]:
        if kind == "ESC" and value == "PRESS":
            frame = context.scene.frame_current
            self.operator.report(
                {"INFO"},
                f"Stopped handing over at frame {frame}: the simulation is correct up to "
                "there and plays on from it; a replay from the start shows every cut",
            )
            return self._end_hand_over(context)
        if kind != "TIMER":
            return {"RUNNING_MODAL"}
        finished = self.hand_over.advance(HAND_OVER_SECONDS, on_frame=context.window_manager.progress_update)
        if finished:
            return self._end_hand_over(context)
        self._show_hand_over_progress(context)
        return {"RUNNING_MODAL"}

    def _show_hand_over_progress(self, context) -> None:
        done, total = self.hand_over.done, self.hand_over.total
        self._set_texts(
            context, f"Blade Mode: handing the pieces to the simulation, {done} of {total} frames… Esc to stop here"
        )

    def _end_hand_over(self, context) -> set[str]:
        if self.timer is not None:
            context.window_manager.event_timer_remove(self.timer)
            self.timer = None
        context.window_manager.progress_end()
        self.hand_over = None
        self._set_texts(context, None)
        return self.result

    def finish(self, context) -> None:
        """Put back what blade mode changed: slow motion, playback, drawing, header."""
        blade_draw.remove_handler(self.draw_handle)
        self.draw_handle = None
        scene = context.scene
        # The hand-over that follows re-runs the simulation anyway.
        slow_motion.end_slow_motion(scene, settle=not handoff.waiting(scene))
        if self.started_playback and context.screen.is_animation_playing:
            bpy.ops.screen.animation_cancel(restore_frame=False)
        self._set_texts(context, None)
        self._redraw()

    def abandon(self, context) -> None:
        """Blender ended blade mode itself (a file is loaded, the window closes): key the hand-over, do not re-run."""
        if self.hand_over is not None:
            self._end_hand_over(context)
            return
        self.finish(context)
        try:
            handoff.hand_over(context.scene)
        except ValueError as error:
            log.warning("the cut pieces could not be handed to the simulation: %s", error)

    def _set_texts(self, context, text) -> None:
        if self.area is not None:
            self.area.header_text_set(text)
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def _redraw(self) -> None:
        if self.area is not None:
            self.area.tag_redraw()


def cut_along_stroke(
    context, region, region_3d, start, end, options: SliceOptions, report=None, *, hand_over: bool = True
) -> list:
    """Cut what a stroke from pixel `start` to `end` hits; returns the new fragments.

    `region` needs `width`/`height`, `region_3d` the view and perspective
    matrices, `is_perspective` and `view_location`: a viewport, or a stand-in
    such as a camera's view (the demo).
    """
    try:
        wedge = stroke_wedge(
            start,
            end,
            region.width,
            region.height,
            np.array(region_3d.perspective_matrix),
            region_3d.is_perspective,
            np.array(region_3d.view_matrix),
            depth_point=tuple(region_3d.view_location),
        )
    except StrokeTooShortError:
        return []
    targets = blade_targets(context, wedge)
    if not targets:
        return []
    return cut_objects(
        context,
        targets,
        wedge.plane.point,
        wedge.plane.normal,
        options,
        report or _log_report,
        hand_over=hand_over,
    )


def _log_report(kinds, message) -> None:
    """Reports made without an operator go to the log, warnings and errors as warnings."""
    log.log(logging.WARNING if {"WARNING", "ERROR"} & set(kinds) else logging.INFO, message)


def blade_targets(context, wedge) -> list:
    """Visible, selectable objects with geometry that the blade's wedge cuts.

    Objects marked uncuttable (or in an uncuttable collection) are passed over, and so are
    passive rigid bodies - the ground, the walls - unless the preferences say otherwise.
    World bounding boxes reject most objects in one vectorized test; the
    rest are confirmed against their evaluated mesh.
    """
    protected = fragments.protected_collections()
    cut_passive = get_preferences(context).cut_passive_bodies
    # selectable_objects are the visible ones that are selectable, also by their collections.
    candidates = [
        obj
        for obj in context.selectable_objects
        if obj.type in mesh_io.MESH_LIKE_TYPES
        and obj.library is None
        and not fragments.uncuttable_reason(obj, protected)
        and (cut_passive or obj.rigid_body is None or obj.rigid_body.type != "PASSIVE")
    ]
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
    positions, corner_verts, offsets = mesh_io.read_shown_faces(obj, depsgraph)  # instances too
    return confirm_hit(wedge, positions, corner_verts, offsets, np.array(obj.matrix_world))


class BLADE_OT_mode(SliceProps, bpy.types.Operator):
    """Draw the blade across the view to cut everything it crosses; time slows while the blade is out"""

    bl_idname = "blade.mode"
    bl_label = "Blade Mode"
    # Not REGISTER: the redo panel would re-run execute(), which cannot replay a session's strokes.
    bl_options = {"UNDO", "BLOCKING"}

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
        region_3d = context.region_data  # in quad view, the region's own view
        if region is None or region.type != "WINDOW" or region_3d is None:
            self.report({"ERROR"}, "Blade mode needs the 3D viewport's main region")
            return {"CANCELLED"}
        self._session = BladeSession(self, context, context.area, region, region_3d)
        self._session.input.move(event.mouse_region_x, event.mouse_region_y)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        return self._session.handle(context, event)

    def cancel(self, context):
        self._session.abandon(context)

    def execute(self, context):
        # Without a window (background mode, a script) there is no blade to draw.
        self.report({"ERROR"}, "Blade mode is interactive; use bpy.ops.blade.slice to cut from a script")
        return {"CANCELLED"}


classes = (BLADE_OT_mode,)
register, unregister = bpy.utils.register_classes_factory(classes)
