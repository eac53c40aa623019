"""`blade.mode`: the modal blade in the 3D viewport.

The operator is a thin shell: events go to a `BladeSession`, which keeps the
pure stroke state (`core.blade_input`), turns strokes into planes
(`core.view_plane`), finds what they hit (`core.hit_test`) and cuts it. Tests
drive a session, or the operator's `modal`, headless with synthetic events.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, Protocol

import bpy
import numpy as np

from ..core.view.blade_input import BladeInput
from ..core.view.hit_test import candidate_mask, confirm_hit, world_bound_boxes
from ..core.view.view_plane import StrokeTooShortError, StrokeWedge, stroke_wedge
from ..cut import fragments, pipeline
from ..cut.errors import SliceError
from ..cut.slicing import SliceOptions
from ..mesh import mesh_io
from ..physics import handoff, rigid_bodies, slow_motion
from . import blade_draw
from .operators import SliceProps, cut_objects
from .preferences import get_preferences

if TYPE_CHECKING:
    from bpy.stub_internal.rna_enums import OperatorReturnItems, WmReportItems

    from .operators import Report

log = logging.getLogger(__name__)

HELP_TEXT = (
    "Blade Mode: drag LMB to cut · click / Space: fixed blade · Wheel, Q/E: turn blade · "
    "Ctrl Wheel, MMB: navigate · Ctrl Z: undo a cut · Esc / RMB: leave"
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
ENTER_UNDO_MESSAGE = "Enter Blade Mode"


Pixel = tuple[float, float]  # a point in region pixels


def push_undo(message: str) -> None:
    """One undo step per cut, so the artist can step back through a blade session."""
    bpy.ops.ed.undo_push(message=message)


class Blade(Protocol):
    """What a session needs of its operator: `BLADE_OT_mode`, or `ScriptedBlade` for a stay from a script."""

    physics: bool

    def slice_options(self, context: bpy.types.Context) -> SliceOptions: ...

    def report(self, kinds: set[WmReportItems], message: str, /) -> None: ...


class ViewRegion(Protocol):
    """A region's size in pixels: a viewport's, or a stand-in's (a camera's view in the demo)."""

    @property
    def width(self) -> int: ...

    @property
    def height(self) -> int: ...


class View(Protocol):
    """The view the blade is drawn in: a `RegionView3D`, or a stand-in with the same matrices."""

    @property
    def perspective_matrix(self) -> Any: ...

    @property
    def view_matrix(self) -> Any: ...

    @property
    def is_perspective(self) -> bool: ...

    @property
    def view_location(self) -> Any: ...


class BladeSession:
    """One stay in blade mode: its stroke state, what it changed, how many cuts it made.

    The pieces of every cut are rigid bodies from the cut on (`handoff`), and
    the stay runs slowed down in Bullet itself: leaving only eases time back.
    """

    def __init__(
        self,
        operator: Blade,
        context: bpy.types.Context,
        area: bpy.types.Area | None,
        region: ViewRegion,
        region_3d: View,
        *,
        play: bool = True,
    ) -> None:
        self.operator = operator
        self.area, self.region, self.region_3d = area, region, region_3d
        self.input = BladeInput(region.width, region.height)
        self.cuts = 0
        self.undone = 0  # cuts undone with Ctrl Z that Ctrl Shift Z can redo
        self.fragments_made = 0
        self.draw_handle: object | None = None
        self.started_playback = False
        self.result: set[OperatorReturnItems] = {"CANCELLED"}
        scene = pipeline.scene_of(context)
        state = slow_motion.settings(scene)
        if state.enabled and operator.physics:
            # Slow motion keys the world's time scale; the first cut would make the world too late.
            rigid_bodies.ensure_rigid_body_world(scene)
        slow_motion.begin_slow_motion(scene)
        push_undo(ENTER_UNDO_MESSAGE)  # Ctrl Z inside blade mode steps back to here at most
        screen = context.screen
        if play and state.enabled and state.start_playback and screen is not None and not screen.is_animation_playing:
            bpy.ops.screen.animation_play()
            self.started_playback = True
        if area is not None:
            self.draw_handle = blade_draw.add_handler(self)
        self._set_texts(context, HELP_TEXT)

    # -- events -----------------------------------------------------------------

    def handle(self, context: bpy.types.Context, event: bpy.types.Event) -> set[OperatorReturnItems]:
        """Act on one event; returns the modal's result set."""
        kind, value = event.type, event.value
        x, y = event.mouse_region_x, event.mouse_region_y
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
        elif kind == "Z" and value == "PRESS" and event.ctrl:
            self.undo(context, redo=event.shift)
        elif kind in TURN_KEYS and value == "PRESS":
            self.input.turn(TURN_KEYS[kind])
        elif kind in {"SPACE", "RET", "NUMPAD_ENTER"} and value == "PRESS":
            self.input.move(x, y)
            self.cut(context, *self.input.fixed_blade())
        self._redraw()
        return {"RUNNING_MODAL"}

    # -- cutting ------------------------------------------------------------------

    def cut(self, context: bpy.types.Context, start: Pixel, end: Pixel) -> list[bpy.types.Object]:
        """Cut everything the stroke from `start` to `end` (region pixels) hits; one undo step per cut."""
        try:
            options = self.operator.slice_options(context)
        except SliceError as error:
            self.operator.report({"ERROR"}, str(error))
            return []
        made = cut_along_stroke(context, self.region, self.region_3d, start, end, options, self.operator.report)
        if made:
            self.cuts += 1
            self.undone = 0
            self.fragments_made += len(made)
            push_undo(UNDO_MESSAGE)
        return made

    def undo(self, context: bpy.types.Context, redo: bool = False) -> bool:
        """Undo the last cut of this stay (or redo one undone), staying in blade mode; False if there is none.

        Blender's undo restores the scene as it was, but not Bullet's state:
        the simulation is re-run to the frame shown (`handoff.make_live`).
        """
        if (self.undone if redo else self.cuts) == 0:
            return False
        bpy.ops.ed.redo() if redo else bpy.ops.ed.undo()
        self.cuts += 1 if redo else -1
        self.undone += -1 if redo else 1
        handoff.make_live(pipeline.scene_of(bpy.context))  # undo replaced the scene `context` held
        return True

    # -- leaving ------------------------------------------------------------------

    def leave(self, context: bpy.types.Context) -> set[OperatorReturnItems]:
        """Leave blade mode: time eases back and the simulation plays on; nothing is re-run."""
        self.result = {"FINISHED"} if self.cuts else {"CANCELLED"}
        self.finish(context)
        return self.result

    def finish(self, context: bpy.types.Context) -> None:
        """Put back what blade mode changed: slow motion, playback, drawing, header."""
        blade_draw.remove_handler(self.draw_handle)
        self.draw_handle = None
        slow_motion.end_slow_motion(pipeline.scene_of(context))
        if self.started_playback and context.screen is not None and context.screen.is_animation_playing:
            bpy.ops.screen.animation_cancel(restore_frame=False)
        self._set_texts(context, None)
        self._redraw()

    def abandon(self, context: bpy.types.Context) -> None:
        """Blender ended blade mode itself (a file is loaded, the window closes)."""
        self.finish(context)

    def _set_texts(self, context: bpy.types.Context, text: str | None) -> None:
        if self.area is not None:
            self.area.header_text_set(text)
            if context.workspace is not None:
                context.workspace.status_text_set(text)

    def _redraw(self) -> None:
        if self.area is not None:
            self.area.tag_redraw()


class ScriptedBlade:
    """What a session needs of the operator, for a stay driven from Python (`blade_stay`)."""

    def __init__(self, **settings: Any) -> None:
        self.options = SliceOptions(**settings)
        self.physics = self.options.physics
        self.reports: list[tuple[set[WmReportItems], str]] = []

    def slice_options(self, context: bpy.types.Context) -> SliceOptions:
        return self.options

    def report(self, kinds: set[WmReportItems], message: str, /) -> None:
        self.reports.append((set(kinds), message))
        _log_report(kinds, message)


class BladeStay:
    """A stay in blade mode driven from a script: strokes in region pixels, frames stepped one by one."""

    def __init__(self, context: bpy.types.Context, region: ViewRegion, region_3d: View, **settings: Any) -> None:
        self.context = context
        self.blade = ScriptedBlade(**settings)
        self.session = BladeSession(self.blade, context, None, region, region_3d, play=False)

    @property
    def reports(self) -> list[tuple[set[WmReportItems], str]]:
        """What the stay told the artist: (kinds, message) pairs."""
        return self.blade.reports

    def stroke(self, start: Sequence[float], end: Sequence[float]) -> list[bpy.types.Object]:
        """Cut what a stroke from pixel `start` to `end` hits, as a drag in blade mode; returns the new pieces."""
        return self.session.cut(self.context, (start[0], start[1]), (end[0], end[1]))

    def step(self, frames: int = 1) -> None:
        """Play `frames` frames on (slowly, as blade mode plays them)."""
        scene = pipeline.scene_of(self.context)
        for _ in range(frames):
            scene.frame_set(scene.frame_current + 1)

    def undo(self) -> bool:
        """Ctrl Z in blade mode: undo the last stroke and stay."""
        return self.session.undo(self.context)

    def leave(self) -> None:
        self.session.leave(self.context)


@contextmanager
def blade_stay(context: bpy.types.Context, region: ViewRegion, region_3d: View, **settings: Any) -> Iterator[BladeStay]:
    """Blade mode from a script, as the modal runs it; leaving it on exit.

        with blade_slice.blade_stay(bpy.context, region, region_3d) as stay:
            stay.stroke((400, 300), (700, 320))
            stay.step(20)

    `region` needs `width`/`height`, `region_3d` the view and perspective
    matrices (a viewport's, or a camera's stand-in); `settings` are
    `SliceOptions` fields. Cuts happen at the frame shown.
    """
    stay = BladeStay(context, region, region_3d, **settings)
    try:
        yield stay
    finally:
        stay.leave()


def cut_along_stroke(
    context: bpy.types.Context,
    region: ViewRegion,
    region_3d: View,
    start: Pixel,
    end: Pixel,
    options: SliceOptions,
    report: Report | None = None,
) -> list[bpy.types.Object]:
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
    )


def _log_report(kinds: set[WmReportItems], message: str, /) -> None:
    """Reports made without an operator go to the log, warnings and errors as warnings."""
    log.log(logging.WARNING if {"WARNING", "ERROR"} & set(kinds) else logging.INFO, message)


def blade_targets(context: bpy.types.Context, wedge: StrokeWedge) -> list[bpy.types.Object]:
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
    view_layer = context.view_layer
    assert view_layer is not None  # the selectable objects are its objects
    boxes = world_bound_boxes(*bounds_and_matrices(view_layer, candidates))
    hit = candidate_mask(wedge, boxes)
    depsgraph = context.evaluated_depsgraph_get()
    return [obj for obj, in_box in zip(candidates, hit) if in_box and _mesh_hit(obj, wedge, depsgraph)]


def bounds_and_matrices(
    view_layer: bpy.types.ViewLayer, objects: Sequence[bpy.types.Object]
) -> tuple[np.ndarray, np.ndarray]:
    """The local `bound_box` corners (N, 8, 3) and the `matrix_world`s (N, 4, 4) of `objects`, all of the view
    layer: read for all its objects at once, which costs less than reading them one by one from a few dozen
    objects on (0.5 against 23 ms for 2,000)."""
    layer_objects = view_layer.objects
    count = len(layer_objects)
    corners = np.empty(count * 24, dtype=np.float64)
    layer_objects.foreach_get("bound_box", corners)
    matrices = np.empty(count * 16, dtype=np.float64)
    layer_objects.foreach_get("matrix_world", matrices)  # column by column
    index = {obj: k for k, obj in enumerate(layer_objects)}
    rows = [index[obj] for obj in objects]
    return corners.reshape(count, 8, 3)[rows], matrices.reshape(count, 4, 4).transpose(0, 2, 1)[rows]


def _mesh_hit(obj: bpy.types.Object, wedge: StrokeWedge, depsgraph: bpy.types.Depsgraph) -> bool:
    positions, corner_verts, offsets = mesh_io.read_shown_faces(obj, depsgraph)  # instances too
    return confirm_hit(wedge, positions, corner_verts, offsets, np.array(obj.matrix_world))


class BLADE_OT_mode(SliceProps, bpy.types.Operator):
    """Draw the blade across the view to cut everything it crosses; time slows while the blade is out"""

    bl_idname = "blade.mode"
    bl_label = "Blade Mode"
    # Not REGISTER: the redo panel would re-run execute(), which cannot replay a session's strokes.
    bl_options = {"UNDO", "BLOCKING"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        if context.area is None or context.area.type != "VIEW_3D":
            cls.poll_message_set("Blade mode runs in a 3D viewport")
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Blade mode works in Object Mode")
            return False
        return True

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[OperatorReturnItems]:
        region = context.region
        region_3d = context.region_data  # in quad view, the region's own view
        if region is None or region.type != "WINDOW" or region_3d is None:
            self.report({"ERROR"}, "Blade mode needs the 3D viewport's main region")
            return {"CANCELLED"}
        self._session = BladeSession(self, context, context.area, region, region_3d)
        self._session.input.move(event.mouse_region_x, event.mouse_region_y)
        window_manager = context.window_manager
        assert window_manager is not None  # a context that invokes an operator has one
        window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[OperatorReturnItems]:
        return self._session.handle(context, event)

    def cancel(self, context: bpy.types.Context) -> None:
        self._session.abandon(context)

    def execute(self, context: bpy.types.Context) -> set[OperatorReturnItems]:
        # Without a window (background mode, a script) there is no blade to draw.
        self.report({"ERROR"}, "Blade mode is interactive; use bpy.ops.blade.slice to cut from a script")
        return {"CANCELLED"}


classes = (BLADE_OT_mode,)
register, unregister = bpy.utils.register_classes_factory(classes)  # type: ignore[misc]
