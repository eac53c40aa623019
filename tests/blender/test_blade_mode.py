"""Blade mode driven headless with synthetic events on the startup screen's 3D view.

A `BladeSession` is what `blade.mode` runs between invoke and leaving; here
it gets the events a viewport would send (press, drag, release, wheel, keys,
Esc) inside `context.temp_override` of the startup 3D view. The operator
itself cannot be made headless (`bpy.ops.blade.mode('INVOKE_DEFAULT')` runs
execute() in background mode), so its invoke/modal/cancel are called as plain
functions with an operator stand-in.

Views other than the startup perspective viewport are stand-in region_3ds
(see test_view_plane_bpy.py: headless matrices never update): the scene
camera's perspective and orthographic matrices, and turned views made with
`tests.support.views.look_at` and random up vectors.

Undo is Blender's own: `ed.undo_push` and `ed.undo` work headless once a push
has made the undo stack, so the undo test undoes the session step by step; the
count of pushes comes from a spy that calls through to `push_undo`.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.core.motion.time_ramp import ramp_value  # noqa: E402
from blade_slice.core.view.blade_input import TURN_STEP  # noqa: E402
from blade_slice.core.view.view_plane import region_to_ray, stroke_wedge, world_to_region  # noqa: E402
from blade_slice.cut import fragments  # noqa: E402
from blade_slice.physics import handoff, live_run, motion_record, rigid_bodies, slow_motion  # noqa: E402
from blade_slice.ui import blade_draw, blade_mode  # noqa: E402
from blade_slice.ui.operators import SliceProps  # noqa: E402
from tests.support.views import look_at, orthographic_projection, perspective_projection, view_args  # noqa: E402

VIEW_KINDS = ("viewport", "camera", "camera_ortho", "turned_0", "turned_1", "turned_ortho_0", "turned_ortho_1")
QUARTER_TURN_STEPS = round(math.radians(90.0) / TURN_STEP)


@pytest.fixture(scope="module", autouse=True)
def registered():
    for module in (motion_record, live_run, slow_motion, blade_mode):
        module.register()
    yield
    for module in (blade_mode, slow_motion, live_run, motion_record):
        module.unregister()


def in_view(view3d):
    return bpy.context.temp_override(window=view3d.window, area=view3d.area, region=view3d.region)


class OperatorStandIn:
    """What a session needs of `BLADE_OT_mode`: its `SliceProps` values, `slice_options`, `report`."""

    slice_options = SliceProps.slice_options

    def __init__(self, **settings):
        properties = bpy.ops.blade.mode.get_rna_type().properties
        for name in SliceProps.__annotations__:
            setattr(self, name, settings.get(name, properties[name].default))
        unknown = set(settings) - set(SliceProps.__annotations__)
        assert not unknown, unknown
        self.properties = SimpleNamespace(is_property_set=lambda name: name in settings)
        self.reports = []

    def report(self, kinds, message):
        self.reports.append((set(kinds), message))


class ContextWith:
    """The real context with some members replaced."""

    def __init__(self, context, **members):
        self._context = context
        vars(self).update(members)

    def __getattr__(self, name):
        return getattr(self._context, name)


def event(kind, value="PRESS", at=(0.0, 0.0), ctrl=False, shift=False, alt=False):
    x, y = at
    return SimpleNamespace(
        type=kind,
        value=value,
        mouse_region_x=int(round(x)),
        mouse_region_y=int(round(y)),
        ctrl=ctrl,
        shift=shift,
        alt=alt,
    )


def drag(session, context, start, end):
    """Press at `start`, move half way and to `end`, release there; the results of each event."""
    middle = (np.asarray(start) + np.asarray(end)) / 2.0
    return [
        session.handle(context, event("LEFTMOUSE", "PRESS", start)),
        session.handle(context, event("MOUSEMOVE", "NOTHING", middle)),
        session.handle(context, event("MOUSEMOVE", "NOTHING", end)),
        session.handle(context, event("LEFTMOUSE", "RELEASE", end)),
    ]


def click(session, context, at):
    session.handle(context, event("LEFTMOUSE", "PRESS", at))
    return session.handle(context, event("LEFTMOUSE", "RELEASE", at))


def cut_sources():
    """Names of the objects that fragments were cut from."""
    return {obj[fragments.SOURCE_KEY] for obj in bpy.data.objects if fragments.SOURCE_KEY in obj}


# -- views ---------------------------------------------------------------------


def stand_in_view(kind, region):
    """A stand-in region_3d (what a session reads of one) for a view kind other than the real viewport."""
    if kind.startswith("camera"):
        camera = bpy.context.scene.camera
        camera.data.type = "ORTHO" if kind == "camera_ortho" else "PERSP"
        depsgraph = bpy.context.evaluated_depsgraph_get()
        winmat = np.array(camera.calc_matrix_camera(depsgraph, x=region.width, y=region.height))
        view_matrix = np.array(camera.matrix_world.inverted())
        eye, forward = np.array(camera.matrix_world)[:3, 3], -np.array(camera.matrix_world)[:3, 2]
        focus = eye + forward * (forward @ -eye)  # on the camera's axis, level with the origin
        return SimpleNamespace(
            view_matrix=view_matrix,
            perspective_matrix=winmat @ view_matrix,
            is_perspective=camera.data.type == "PERSP",
            view_location=tuple(focus),
            view_perspective="CAMERA",
        )
    seed = int(kind[-1])
    ortho = kind.startswith("turned_ortho")
    rng = np.random.default_rng([seed, ortho])
    focus = rng.uniform(-2.0, 2.0, 3)
    away = rng.normal(size=3)
    view_matrix = look_at(focus + 15.0 * away / np.linalg.norm(away), focus, rng.normal(size=3))
    aspect = region.height / region.width
    if ortho:
        projection = orthographic_projection(-7.0, 7.0, -7.0 * aspect, 7.0 * aspect, 0.1, 100.0)
    else:
        projection = perspective_projection(-0.05, 0.05, -0.05 * aspect, 0.05 * aspect, 0.1, 100.0)
    return SimpleNamespace(
        view_matrix=view_matrix,
        perspective_matrix=projection @ view_matrix,
        is_perspective=not ortho,
        view_location=tuple(focus),
        view_perspective="ORTHO" if ortho else "PERSP",
    )


def view_of(kind, view3d):
    return view3d.region_3d if kind == "viewport" else stand_in_view(kind, view3d.region)


def pixel(region, region_3d, point):
    return world_to_region(
        np.asarray(point, dtype=np.float64), region.width, region.height, np.array(region_3d.perspective_matrix)
    )


def add_cube(name, location, size):
    bpy.ops.mesh.primitive_cube_add(size=size, location=tuple(location))
    cube = bpy.context.active_object
    cube.name = name
    return cube


class CubeRow:
    """Five cubes in a row across the view, level with its focus, spanning 60 % of the region's width.

    `point(k)` is the row's point at index k (cubes at 0..4, the gaps between
    them at 0.5, 1.5, ...), `behind(k, depth)` a point on the view ray through
    `point(k)`, `depth` row spacings further away.
    """

    def __init__(self, region, region_3d):
        self.region, self.region_3d = region, region_3d
        view_inverse = np.linalg.inv(np.array(region_3d.view_matrix))
        self.right, self.focus = view_inverse[:3, 0], np.array(region_3d.view_location, dtype=np.float64)
        pixels_per_unit = np.linalg.norm(
            pixel(region, region_3d, self.focus + self.right) - pixel(region, region_3d, self.focus)
        )
        self.spacing = 0.6 * region.width / (4.0 * pixels_per_unit)
        self.size = self.spacing * 0.8 / 3.0
        self.cubes = [add_cube(f"Row{k}", self.point(k), self.size) for k in range(5)]
        self.cube_names = [cube.name for cube in self.cubes]  # cuts without physics remove the cubes

    def point(self, k):
        return self.focus + (k - 2.0) * self.spacing * self.right

    def pixel(self, k):
        return pixel(self.region, self.region_3d, self.point(k))

    def behind(self, k, depth):
        at = self.pixel(k)
        _, direction = region_to_ray(at[0], at[1], *view_args(self.region, self.region_3d))
        return self.point(k) + direction * (depth * self.spacing)

    def names(self, *indices):
        return {self.cube_names[k] for k in indices}


def crossed_by_plane(wedge, obj):
    corners = np.array(obj.matrix_world) @ np.column_stack([[tuple(c) for c in obj.bound_box], np.ones(8)]).T
    return np.ptp(np.sign(wedge.plane.signed_distance(corners[:3].T))) == 2


# -- entering and leaving ----------------------------------------------------------


def test_entering_slows_time_and_starts_playback_leaving_restores_both(view3d):
    scene = bpy.context.scene
    settings = slow_motion.settings(scene)
    settings.target_scale, settings.ramp_frames = 0.2, 6
    assert scene.rigidbody_world is None  # the startup scene has none: blade mode makes it
    scene.frame_set(10)
    with in_view(view3d):
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        assert settings.active and settings.begin_frame == 10
        assert bpy.context.screen.is_animation_playing and session.started_playback
        for f in range(8, 20):
            assert rigid_bodies.time_scale_at(scene, f) == pytest.approx(ramp_value(1.0, 0.2, 6, f - 10), abs=1e-6)
        handle = session.draw_handle
        assert handle is not None

        scene.frame_set(30)  # what playback would have done meanwhile
        assert session.handle(bpy.context, event("ESC")) == {"CANCELLED"}  # no cuts
        assert not settings.active
        assert not bpy.context.screen.is_animation_playing
        for f in range(30, 40):
            assert rigid_bodies.time_scale_at(scene, f) == pytest.approx(ramp_value(0.2, 1.0, 6, f - 30), abs=1e-6)
        assert rigid_bodies.time_scale_at(scene, 100) == pytest.approx(1.0)
        assert session.draw_handle is None
        with pytest.raises(ValueError):  # already removed
            bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")


@pytest.mark.parametrize("leave", ["ESC", "RIGHTMOUSE"])
def test_leaving_by_esc_or_right_click_after_cuts_finishes(view3d, leave):
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        drag(session, bpy.context, row.pixel(1.5), row.pixel(2.5))
        assert session.cuts == 1
        assert session.handle(bpy.context, event(leave)) == {"FINISHED"}
        assert not slow_motion.settings(bpy.context.scene).active
        assert session.draw_handle is None


def test_playback_is_started_only_when_asked_and_stopped_only_if_started(view3d):
    scene = bpy.context.scene
    settings = slow_motion.settings(scene)
    with in_view(view3d):
        context = bpy.context
        settings.start_playback = False
        session = blade_mode.BladeSession(OperatorStandIn(), context, view3d.area, view3d.region, view3d.region_3d)
        assert settings.active and not context.screen.is_animation_playing
        session.leave(context)

        settings.start_playback = True
        bpy.ops.screen.animation_play()  # the artist was playing already
        session = blade_mode.BladeSession(OperatorStandIn(), context, view3d.area, view3d.region, view3d.region_3d)
        assert not session.started_playback
        session.leave(context)
        assert context.screen.is_animation_playing
        bpy.ops.screen.animation_cancel(restore_frame=False)


def test_with_slow_motion_off_nothing_slows_and_nothing_plays(view3d):
    scene = bpy.context.scene
    settings = slow_motion.settings(scene)
    settings.enabled = False
    assert settings.start_playback  # greyed out in the panel: it goes with slow motion
    with in_view(view3d):
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        assert not settings.active and not bpy.context.screen.is_animation_playing
        assert scene.rigidbody_world is None and scene.animation_data is None
        session.leave(bpy.context)
    assert scene.animation_data is None


def test_header_and_status_bar_say_what_the_keys_do(view3d, monkeypatch):
    statuses = []
    monkeypatch.setattr(bpy.types.WorkSpace, "status_text_set", lambda workspace, text: statuses.append(text))
    headers = []
    area = SimpleNamespace(header_text_set=headers.append, tag_redraw=lambda: None)
    with in_view(view3d):
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, area, view3d.region, view3d.region_3d)
        assert headers == statuses == [blade_mode.HELP_TEXT]
        for words in ("LMB", "Wheel", "Q/E", "Space", "MMB", "Esc", "RMB"):
            assert words in blade_mode.HELP_TEXT
        session.handle(bpy.context, event("ESC"))
    assert headers == statuses == [blade_mode.HELP_TEXT, None]  # None gives Blender's own text back


# -- cutting -------------------------------------------------------------------


@pytest.mark.parametrize("kind", VIEW_KINDS)
def test_a_drag_cuts_what_the_stroke_sweeps_and_only_that(view3d, kind, monkeypatch):
    region, region_3d = view3d.region, view_of(kind, view3d)
    pushes = []
    monkeypatch.setattr(blade_mode, "push_undo", pushes.append)
    with in_view(view3d):
        row = CubeRow(region, region_3d)
        # On the view rays through the row's cubes 1-3, so in the plane and the wedge.
        behind = add_cube("Behind", row.behind(1, 2.0), row.size)
        hidden = add_cube("Hidden", row.behind(2, 2.0), row.size)
        hidden.hide_set(True)
        unselectable = add_cube("Unselectable", row.behind(3, 2.0), row.size)
        unselectable.hide_select = True
        disabled = add_cube("Disabled", row.behind(1, 4.0), row.size)
        disabled.hide_viewport = True
        locked = add_cube("InLockedCollection", row.behind(3, 4.0), row.size)
        collection = bpy.data.collections.new("Locked")
        bpy.context.scene.collection.children.link(collection)
        for owner in locked.users_collection:
            owner.objects.unlink(locked)
        collection.objects.link(locked)
        collection.hide_select = True
        bpy.context.view_layer.update()

        start, end = row.pixel(0.5), row.pixel(3.5)  # from the gap after cube 0 to the gap before cube 4
        wedge = stroke_wedge(start, end, *view_args(region, region_3d), depth_point=region_3d.view_location)
        for cube in row.cubes:  # the plane crosses the whole row...
            assert crossed_by_plane(wedge, cube)
        for cube in (behind, hidden, unselectable, disabled, locked):
            assert crossed_by_plane(wedge, cube)

        operator = OperatorStandIn()
        session = blade_mode.BladeSession(operator, bpy.context, view3d.area, region, region_3d)
        results = drag(session, bpy.context, start, end)
        assert results == [{"RUNNING_MODAL"}] * 4
        # ...the stroke only cubes 1-3 and what is visible and selectable behind them.
        assert cut_sources() == row.names(1, 2, 3) | {"Behind"}
        assert (session.cuts, session.fragments_made) == (1, 8)
        assert pushes == [blade_mode.ENTER_UNDO_MESSAGE, blade_mode.UNDO_MESSAGE]
        assert operator.reports == [({"INFO"}, "Cut 4 objects into 8 pieces")]
        made = list(bpy.context.selected_objects)  # the new fragments, and only they
        assert len(made) == 8 and all(fragments.SOURCE_KEY in obj for obj in made)
        session.leave(bpy.context)


def test_a_stroke_that_misses_cuts_nothing_and_pushes_no_undo(view3d, monkeypatch):
    pushes = []
    monkeypatch.setattr(blade_mode, "push_undo", pushes.append)
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        above = row.pixel(2) + (0.0, 0.25 * view3d.region.height)
        drag(session, bpy.context, above - (300.0, 0.0), above + (300.0, 0.0))
        assert (session.cuts, cut_sources(), pushes) == (0, set(), [blade_mode.ENTER_UNDO_MESSAGE])
        assert session.handle(bpy.context, event("ESC")) == {"CANCELLED"}


def test_the_wheel_turns_the_fixed_blade_about_the_cursor_and_a_click_cuts(view3d, monkeypatch):
    pushes = []
    monkeypatch.setattr(blade_mode, "push_undo", pushes.append)
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        session = blade_mode.BladeSession(
            OperatorStandIn(physics=False), bpy.context, view3d.area, view3d.region, view3d.region_3d
        )
        context = bpy.context
        for _ in range(QUARTER_TURN_STEPS):
            assert session.handle(context, event("WHEELUPMOUSE", at=row.pixel(1))) == {"RUNNING_MODAL"}
        assert session.input.angle == pytest.approx(math.pi / 2.0)
        click(session, context, row.pixel(1))  # an upright blade through cube 1 only
        assert cut_sources() == row.names(1)

        for _ in range(QUARTER_TURN_STEPS):  # a quarter turn back, by keys: along the row
            session.handle(context, event("Q", at=row.pixel(3)))
        assert session.input.angle == pytest.approx(0.0, abs=1e-12)
        fragments_of_cube_1 = {
            obj.name for obj in bpy.data.objects if obj.get(fragments.SOURCE_KEY) == row.cube_names[1]
        }
        assert len(fragments_of_cube_1) == 2
        session.handle(context, event("MOUSEMOVE", "NOTHING", row.pixel(3)))
        session.handle(context, event("SPACE", at=row.pixel(3)))
        # The rest of the row, and both fragments of cube 1 (which took its place) with it.
        assert cut_sources() == row.names(0, 2, 3, 4) | fragments_of_cube_1
        assert (session.cuts, pushes) == (2, [blade_mode.ENTER_UNDO_MESSAGE] + [blade_mode.UNDO_MESSAGE] * 2)
        session.leave(context)


def test_navigation_passes_through_and_does_not_turn_the_blade(view3d):
    with in_view(view3d):
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        for kind, ctrl in (
            ("WHEELUPMOUSE", True),
            ("WHEELDOWNMOUSE", True),
            ("MIDDLEMOUSE", False),
            ("NUMPAD_5", False),
            ("TRACKPADPAN", False),
        ):
            assert session.handle(bpy.context, event(kind, ctrl=ctrl)) == {"PASS_THROUGH"}
        assert session.input.angle == 0.0
        session.leave(bpy.context)


def test_esc_or_right_click_while_dragging_drops_the_stroke_only(view3d):
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        context = bpy.context
        for leave in ("ESC", "RIGHTMOUSE"):
            session.handle(context, event("LEFTMOUSE", "PRESS", row.pixel(0.5)))
            session.handle(context, event("MOUSEMOVE", "NOTHING", row.pixel(3.5)))
            assert session.handle(context, event(leave)) == {"RUNNING_MODAL"}
            assert not session.input.dragging
            assert session.handle(context, event("LEFTMOUSE", "RELEASE", row.pixel(3.5))) == {"RUNNING_MODAL"}
        assert (session.cuts, cut_sources()) == (0, set())
        assert slow_motion.settings(context.scene).active and session.draw_handle is not None
        session.leave(context)


def test_every_cut_is_its_own_undo_step(view3d, monkeypatch):
    pushes = []
    monkeypatch.setattr(
        blade_mode, "push_undo", lambda message: (pushes.append(message), bpy.ops.ed.undo_push(message=message))
    )
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        bpy.ops.ed.undo_push(message="Before blade mode")  # the artist's last step
        states = [{obj.name for obj in bpy.data.objects}]
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        states.append(states[0])  # entering pushes a step of its own: the slow motion's keys, the world
        for k in (1, 2, 3):  # across one cube each
            drag(session, bpy.context, row.pixel(k) - (0.0, 40.0), row.pixel(k) + (0.0, 40.0))
            states.append({obj.name for obj in bpy.data.objects})
        session.leave(bpy.context)
        bpy.ops.ed.undo_push(message=blade_mode.BLADE_OT_mode.bl_label)  # the operator's UNDO flag does this
        assert pushes == [blade_mode.ENTER_UNDO_MESSAGE] + [blade_mode.UNDO_MESSAGE] * 3 and session.cuts == 3
        assert all(len(later - earlier) in (0, 2) for earlier, later in zip(states, states[1:]))
        for state in reversed(states):  # leaving's step first, then each cut's, then entering's
            assert bpy.ops.ed.undo() == {"FINISHED"}
            assert {obj.name for obj in bpy.data.objects} == state
        assert bpy.context.scene.rigidbody_world is None  # made by the session, undone with entering


def test_ctrl_z_undoes_the_last_stroke_and_stays_in_blade_mode(view3d):
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        scene = bpy.context.scene
        context = bpy.context
        session = blade_mode.BladeSession(OperatorStandIn(), context, view3d.area, view3d.region, view3d.region_3d)
        scene.frame_set(2)
        drag(session, context, row.pixel(1) - (0.0, 40.0), row.pixel(1) + (0.0, 40.0))
        after_first = {obj.name for obj in bpy.data.objects}
        scene.frame_set(3)
        drag(session, context, row.pixel(3) - (0.0, 40.0), row.pixel(3) + (0.0, 40.0))
        assert session.cuts == 2
        assert session.handle(context, event("Z", ctrl=True)) == {"RUNNING_MODAL"}
        assert session.cuts == 1 and {obj.name for obj in bpy.data.objects} == after_first
        scene = bpy.context.scene  # undo replaced it
        assert scene.frame_current == 2 and motion_record.bullet_is_live(scene)  # re-run: the pieces play on
        assert session.handle(context, event("Z", ctrl=True, shift=True)) == {"RUNNING_MODAL"}  # redo
        assert session.cuts == 2 and len(cut_sources()) == 2
        session.handle(context, event("Z", ctrl=True))
        session.handle(context, event("Z", ctrl=True))
        assert session.cuts == 0 and not cut_sources()
        assert not session.undo(context)  # nothing before blade mode is undone from inside it
        assert slow_motion.settings(bpy.context.scene).active  # still in blade mode, time still slow
        drag(session, context, row.pixel(2) - (0.0, 40.0), row.pixel(2) + (0.0, 40.0))  # and cutting again
        assert session.cuts == 1
        assert session.handle(context, event("ESC")) == {"FINISHED"}


def test_undo_after_leaving_leaves_no_piece_out_of_the_simulation(view3d):
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        context = bpy.context
        session = blade_mode.BladeSession(OperatorStandIn(), context, view3d.area, view3d.region, view3d.region_3d)
        drag(session, context, row.pixel(1) - (0.0, 40.0), row.pixel(1) + (0.0, 40.0))
        session.leave(context)
        bpy.ops.ed.undo_push(message=blade_mode.BLADE_OT_mode.bl_label)
        assert bpy.ops.ed.undo() == {"FINISHED"}
        world = set(context.scene.rigidbody_world.collection.objects)
        pieces = [obj for obj in bpy.data.objects if handoff.FLIGHT_KEY in obj]
        assert len(pieces) == 2 and all(piece in world for piece in pieces)


def test_a_scripted_stay_cuts_steps_and_leaves_like_the_modal(view3d):
    import blade_slice

    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        scene = bpy.context.scene
        start, end = row.pixel(1) - (0.0, 40.0), row.pixel(1) + (0.0, 40.0)
        with blade_slice.blade_stay(bpy.context, view3d.region, view3d.region_3d, separation_speed=2.0) as stay:
            assert slow_motion.settings(scene).active
            pieces = stay.stroke(start, end)
            assert len(pieces) == 2 and all(piece.rigid_body is not None for piece in pieces)
            before = [piece.matrix_world.translation.copy() for piece in pieces]
            stay.step(10)
            assert scene.frame_current == 11
            assert any("Cut 1 object" in message for _, message in stay.reports)
        assert not slow_motion.settings(scene).active  # left on exit
        moved = [(piece.matrix_world.translation - b).length for piece, b in zip(pieces, before)]
        assert all(0.0 < m < 0.5 for m in moved)  # parted, slowly


def test_leaving_re_runs_nothing(view3d):
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        context = bpy.context
        session = blade_mode.BladeSession(OperatorStandIn(), context, view3d.area, view3d.region, view3d.region_3d)
        for f in range(2, 30):
            context.scene.frame_set(f)
        drag(session, context, row.pixel(1.5), row.pixel(2.5))
        changes = []
        bpy.app.handlers.frame_change_pre.append(lambda scene, *args: changes.append(scene.frame_current))
        try:
            assert session.handle(context, event("ESC")) == {"FINISHED"}
        finally:
            bpy.app.handlers.frame_change_pre.pop()
        assert changes == [] and context.scene.frame_current == 29


def test_fragments_can_be_cut_again_on_a_later_frame_with_physics(view3d):
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        scene = bpy.context.scene
        scene.frame_set(5)
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        drag(session, bpy.context, row.pixel(1.5), row.pixel(2.5))  # cube 2, along the row
        halves = {obj.name for obj in bpy.data.objects if obj.get(fragments.SOURCE_KEY) == row.cubes[2].name}
        assert len(halves) == 2
        scene.frame_set(6)  # playback moved on
        drag(session, bpy.context, row.pixel(2) - (0.0, 60.0), row.pixel(2) + (0.0, 60.0))  # across both
        assert cut_sources() == row.names(2) | halves
        assert session.cuts == 2
        session.leave(bpy.context)


def test_fragments_can_be_cut_again_on_the_same_frame_with_physics(view3d):
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        operator = OperatorStandIn()
        session = blade_mode.BladeSession(operator, bpy.context, view3d.area, view3d.region, view3d.region_3d)
        drag(session, bpy.context, row.pixel(1.5), row.pixel(2.5))
        drag(session, bpy.context, row.pixel(2) - (0.0, 60.0), row.pixel(2) + (0.0, 60.0))
        session.leave(bpy.context)
        assert session.cuts == 2, operator.reports


# -- the operator ------------------------------------------------------------------


def test_the_operators_modal_and_cancel_go_to_its_session(view3d):
    with in_view(view3d):
        row = CubeRow(view3d.region, view3d.region_3d)
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        operator = SimpleNamespace(_session=session)
        start, end = row.pixel(1.5), row.pixel(2.5)
        assert blade_mode.BLADE_OT_mode.modal(operator, bpy.context, event("LEFTMOUSE", "PRESS", start)) == {
            "RUNNING_MODAL"
        }
        assert session.input.dragging
        blade_mode.BLADE_OT_mode.modal(operator, bpy.context, event("LEFTMOUSE", "RELEASE", end))
        assert cut_sources() == row.names(2)
        assert blade_mode.BLADE_OT_mode.modal(operator, bpy.context, event("MIDDLEMOUSE")) == {"PASS_THROUGH"}
        # Blender ends a modal itself with cancel() (a file is loaded, the window closes).
        blade_mode.BLADE_OT_mode.cancel(operator, bpy.context)
        assert session.draw_handle is None and not slow_motion.settings(bpy.context.scene).active


def test_invoke_starts_a_session_on_the_viewport_under_the_mouse(view3d):
    handlers = []
    with in_view(view3d):
        context = ContextWith(bpy.context, window_manager=SimpleNamespace(modal_handler_add=handlers.append))
        operator = OperatorStandIn()
        assert blade_mode.BLADE_OT_mode.invoke(
            operator, context, event("B", at=(300.0, 200.0), ctrl=True, shift=True)
        ) == {"RUNNING_MODAL"}
        assert handlers == [operator]
        session = operator._session
        assert session.region == view3d.region and session.region_3d == bpy.context.region_data
        assert session.input.cursor == (300.0, 200.0)
        assert slow_motion.settings(bpy.context.scene).active
        session.leave(bpy.context)

    header = next(r for r in view3d.area.regions if r.type == "HEADER")
    with bpy.context.temp_override(window=view3d.window, area=view3d.area, region=header):
        context = ContextWith(bpy.context, window_manager=SimpleNamespace(modal_handler_add=handlers.append))
        operator = OperatorStandIn()
        assert blade_mode.BLADE_OT_mode.invoke(operator, context, event("B")) == {"CANCELLED"}
        assert operator.reports == [({"ERROR"}, "Blade mode needs the 3D viewport's main region")]
        assert len(handlers) == 1 and not slow_motion.settings(bpy.context.scene).active


def test_poll_wants_a_3d_viewport_in_object_mode_and_a_script_gets_an_error(view3d):
    assert not bpy.ops.blade.mode.poll()  # background mode: no area
    with in_view(view3d):
        assert bpy.ops.blade.mode.poll()
        # Headless, INVOKE_DEFAULT runs execute(), which refuses: there is no blade to draw.
        with pytest.raises(RuntimeError, match="Blade mode is interactive"):
            bpy.ops.blade.mode("INVOKE_DEFAULT")
        assert not slow_motion.settings(bpy.context.scene).active
        bpy.ops.mesh.primitive_cube_add()
        bpy.ops.object.mode_set(mode="EDIT")
        assert not bpy.ops.blade.mode.poll()
        bpy.ops.object.mode_set(mode="OBJECT")


# -- drawing -------------------------------------------------------------------------


def test_the_draw_handler_is_added_and_removed_once(view3d):
    session = SimpleNamespace()
    handle = blade_draw.add_handler(session)
    assert handle is not None
    blade_draw.remove_handler(handle)
    with pytest.raises(ValueError):  # Blender's own check: it is gone
        bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
    blade_draw.remove_handler(None)  # nothing to remove


def test_the_blade_line_is_the_preview_in_its_own_viewport_only(view3d):
    with in_view(view3d):
        session = blade_mode.BladeSession(OperatorStandIn(), bpy.context, view3d.area, view3d.region, view3d.region_3d)
        session.handle(bpy.context, event("MOUSEMOVE", "NOTHING", (400.0, 300.0)))
        (start, end), aim_width = blade_draw.blade_line(session, view3d.area)
        assert (start[:2], end[:2]) == session.input.fixed_blade() and start[2] == end[2] == 0.0
        session.handle(bpy.context, event("LEFTMOUSE", "PRESS", (400.0, 300.0)))
        session.handle(bpy.context, event("MOUSEMOVE", "NOTHING", (700.0, 500.0)))
        (start, end), drag_width = blade_draw.blade_line(session, view3d.area)
        assert (start[:2], end[:2]) == ((400.0, 300.0), (700.0, 500.0))
        assert drag_width > aim_width > 0.0
        other = next(a for a in view3d.window.screen.areas if a != view3d.area)
        assert blade_draw.blade_line(session, other) is None
        session.leave(bpy.context)
