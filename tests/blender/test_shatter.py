"""`blade.shatter` and `shatter_object`: one object cut into N independent, capped pieces.

Pieces are judged by what Blender holds afterwards: each mesh read back with
`mesh_io`, placed by its `matrix_world`, checked by `Mesh.validate` and by
bmesh (closed: every edge between two faces of the same winding). The
operator's modal path runs on a stand-in `self` and a context whose window
manager records the progress calls; Blender's own handler cannot run headless.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import blade_slice.core.fracture.planes as core_shatter  # noqa: E402
from blade_slice.core.fracture.planes import ShatterOptions  # noqa: E402
from blade_slice.cut import pipeline  # noqa: E402
from blade_slice.cut.cap_material import CAP_TAG  # noqa: E402
from blade_slice.cut.fragments import CUTS_KEY, ROOT_KEY, SOURCE_KEY  # noqa: E402
from blade_slice.cut.shatter import BLADE_OT_shatter, Shatter, shatter_object  # noqa: E402
from blade_slice.cut.slicing import SliceError, SliceOptions  # noqa: E402
from blade_slice.ui import timed_steps  # noqa: E402
from tests.support.pieces import is_closed, world_positions, world_volume  # noqa: E402

# Positions are float32 in object space: volumes of a few units agree to about 1e-6 relative.
VOLUME_RELATIVE = 1e-5


pytestmark = pytest.mark.usefixtures("registered_addon")


@pytest.fixture
def ball(add_primitive):
    """A UV sphere with a non-uniform scale and a rotation, so object and world space differ."""
    obj = add_primitive("uv_sphere", segments=24, ring_count=12, location=(0.5, -0.3, 2.0), rotation=(0.3, 0.2, 0.7))
    obj.scale = (1.0, 1.6, 0.7)
    bpy.context.view_layer.update()
    return obj


# -- looking at the result --------------------------------------------------------


def cap_slot_of(piece) -> int:
    """The material slot of the shared cap material."""
    return next(i for i, slot in enumerate(piece.material_slots) if slot.material and slot.material.get(CAP_TAG))


def scene_state() -> dict:
    """Everything a shatter could add to or change in the file."""
    return {
        "objects": sorted((o.name, tuple(map(tuple, o.matrix_world)), o.hide_get()) for o in bpy.data.objects),
        "meshes": sorted(m.name for m in bpy.data.meshes),
        "materials": sorted(m.name for m in bpy.data.materials),
        "collections": sorted(c.name for c in bpy.data.collections),
        "actions": sorted(a.name for a in bpy.data.actions),
        "rigid_body_world": bpy.context.scene.rigidbody_world is not None,
    }


def pieces_of(source_name: str) -> list:
    """The pieces in the file cut from `source_name`, in the order they were made."""
    return [obj for obj in bpy.data.objects if obj.type == "MESH" and obj.get(ROOT_KEY) == source_name]


def check_pieces(pieces, source_name: str, source_volume: float, count: int) -> None:
    assert len(pieces) == count
    assert {p.name for p in pieces_of(source_name)} == {p.name for p in pieces}
    for piece in pieces:  # by default the pieces go to the source's collection (here the scene's)
        assert bpy.context.scene.collection in piece.users_collection
    meshes = {p.data.name for p in pieces}
    assert len(meshes) == count  # independent: no two pieces share a mesh
    total = 0.0
    for piece in pieces:
        assert piece.data.users == 1
        assert piece.data.validate(verbose=True) is False
        assert is_closed(piece.data)
        assert piece[ROOT_KEY] == source_name and piece[SOURCE_KEY] == source_name and piece[CUTS_KEY] == 1
        assert any(polygon.material_index == cap_slot_of(piece) for polygon in piece.data.polygons)
        volume = world_volume(piece)
        assert volume > 0
        total += volume
    assert total == pytest.approx(source_volume, rel=VOLUME_RELATIVE)


# -- shatter_object -----------------------------------------------------------------


@pytest.mark.parametrize("count", [2, 8, 64])
def test_pieces_are_valid_closed_and_add_up_to_the_object(ball, count):
    source_volume = world_volume(ball)
    pieces = shatter_object(ball, count, seed=4, physics=False)
    check_pieces(pieces, "Sphere", source_volume, count)
    assert "Sphere" not in bpy.data.objects  # the pieces replace it
    assert all(p.parent is None for p in pieces)


def test_physics_pieces_are_rigid_bodies_ready_to_fall(ball):
    source_volume = world_volume(ball)
    pieces = shatter_object(ball, 8, seed=4)
    check_pieces(pieces, "Sphere", source_volume, 8)
    scene = bpy.context.scene
    world = scene.rigidbody_world
    assert world is not None
    for piece in pieces:
        assert piece.name in world.collection.objects
        assert piece.rigid_body.type == "ACTIVE" and piece.rigid_body.enabled
        assert not piece.rigid_body.use_start_deactivated
    start = [p.matrix_world.translation.z for p in pieces]
    for frame in range(scene.frame_current, scene.frame_current + 12):
        scene.frame_set(frame)
    assert all(p.visible_get() for p in pieces)
    assert all(p.matrix_world.translation.z < z - 0.1 for p, z in zip(pieces, start))


@pytest.mark.parametrize("keep", [False, True])
def test_with_physics_the_original_goes_unless_kept_or_needed_by_the_frames_before(ball, keep):
    scene = bpy.context.scene
    pieces = shatter_object(ball, 4, seed=4, keep_source=keep)
    assert len(pieces) == 4
    # Shattered on the simulation's first frame: nothing before it needs the whole object.
    assert ("Sphere" in bpy.data.objects) == keep
    later = pieces[0]
    for frame in range(scene.frame_current + 1, scene.frame_current + 6):
        scene.frame_set(frame)
    name = later.name
    made = shatter_object(later, 2, seed=1)
    assert len(made) == 2
    # Later in the simulation the frames before the cut show it whole: it stays, hidden from the cut on.
    assert name in bpy.data.objects and not bpy.data.objects[name].visible_get()


def test_passive_pieces_rest_until_something_hits_them(ball):
    pieces = shatter_object(ball, 8, seed=4, start_deactivated=True)
    scene = bpy.context.scene
    assert "Sphere" not in bpy.data.objects
    assert all(p.rigid_body.use_start_deactivated for p in pieces)
    start = [p.matrix_world.translation.copy() for p in pieces]
    for frame in range(1, 16):
        scene.frame_set(frame)
    assert max((p.matrix_world.translation - s).length for p, s in zip(pieces, start)) == 0.0
    # A box dropped onto them wakes the ones it hits.
    bpy.ops.mesh.primitive_cube_add(size=0.6, location=(0.5, -0.3, 3.6))
    scene.rigidbody_world.collection.objects.link(bpy.context.object)
    scene.rigidbody_world.time_scale = 1.0  # any change re-runs the cache from its start
    for frame in range(1, 40):
        scene.frame_set(frame)
    moved = [(p.matrix_world.translation - s).length for p, s in zip(pieces, start)]
    assert max(moved) > 0.05


def test_the_same_seed_gives_the_same_pieces(add_primitive):
    runs = []
    for seed in (7, 7, 8):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        obj = add_primitive("monkey", location=(0.2, 0.0, 0.4))
        runs.append([world_positions(p) for p in shatter_object(obj, 12, seed=seed, physics=False)])
    first, again, other = runs
    assert len(first) == len(again) >= 12  # one piece per part: an eye cut off is a piece too
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert any(a.shape != b.shape or not np.allclose(a, b) for a, b in zip(first, other))


def test_cuts_aligned_to_a_view_contain_its_direction(add_primitive):
    obj = add_primitive("cube", size=2.0)
    obj.rotation_euler = (0.4, 0.0, 0.9)
    obj.scale = (1.0, 2.0, 1.0)  # the view direction must be taken into object space correctly
    bpy.context.view_layer.update()
    view = np.array([0.3, -0.8, -0.5])
    view /= np.linalg.norm(view)
    pieces = shatter_object(obj, 8, seed=2, view_direction=tuple(view), physics=False)
    checked = 0
    for piece in pieces:
        cap_slot = cap_slot_of(piece)
        rotation = np.array(piece.matrix_world.to_3x3())
        for polygon in piece.data.polygons:
            if polygon.material_index == cap_slot:
                normal = np.linalg.inv(rotation).T @ np.array(polygon.normal)
                assert abs(normal @ view) / np.linalg.norm(normal) < 1e-4
                checked += 1
    assert checked >= 8


def test_pieces_below_the_minimum_size_are_not_cut_again(add_primitive):
    obj = add_primitive("cube", size=1.0)
    obj.scale = (2.0, 2.0, 2.0)  # a 2 m cube: diagonal 3.46 m
    min_size = 2.6
    pieces = shatter_object(obj, 64, seed=6, min_size=min_size, physics=False)
    assert 2 <= len(pieces) < 64
    for piece in pieces:
        corners = world_positions(piece)
        assert np.linalg.norm(np.ptp(corners, axis=0)) < min_size


def test_pieces_that_fail_midway_are_all_removed_with_their_cap_material(ball, monkeypatch):
    def failing_bodies(source, made, *args, **kwargs):
        assert len(made) == 8  # every piece was made before it fails
        raise ValueError("no bodies today")

    monkeypatch.setattr(pipeline, "piece_bodies", failing_bodies)
    before = scene_state()
    with pytest.raises(SliceError, match="Sphere: no bodies today"):
        shatter_object(ball, 8, seed=1)
    assert scene_state() == before


@pytest.mark.parametrize(
    "scale, min_size, message",
    [
        ((1.0, 0.0, 1.0), 0.0, "zero scale"),
        ((1.0, 1.0, 1.0), 2.1, "minimum piece size"),  # the sphere's diagonal is 2 * sqrt(3)
    ],
)
def test_what_cannot_be_shattered_is_refused_and_nothing_changes(ball, scale, min_size, message):
    ball.scale = scale
    ball.rotation_euler = (0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    before = scene_state()
    with pytest.raises(SliceError, match=message):
        shatter_object(ball, 8, min_size=min_size * 1.7)
    assert scene_state() == before


@pytest.mark.parametrize(
    "vertices, edges",
    [
        ([(0.0, 0.0, 0.0)], []),  # a single vertex
        ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [(0, 1), (1, 2), (2, 3), (3, 0)]),  # loose edges, flat
    ],
)
def test_a_mesh_without_faces_is_refused(link_object, vertices, edges):
    mesh = bpy.data.meshes.new("Wire")
    mesh.from_pydata(vertices, edges, [])
    obj = link_object(mesh, "Wire")
    before = scene_state()
    with pytest.raises(SliceError, match="no faces"):
        shatter_object(obj, 4)
    assert scene_state() == before


# -- the steps and cancelling -------------------------------------------------------


def test_a_shatter_cancelled_midway_leaves_the_scene_unchanged(ball):
    before = scene_state()
    shatter = Shatter(bpy.context, ball, ShatterOptions(pieces=32, seed=1), SliceOptions())
    assert shatter.advance(seconds=0.0) is False  # one cut, then time is up
    assert 1 <= shatter.done < shatter.total == 31
    shatter.cancel()
    assert scene_state() == before  # not even the shared cap material


def test_stepping_and_running_at_once_give_the_same_pieces(add_primitive):
    results = []
    for stepped in (True, False):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        obj = add_primitive("torus")
        shatter = Shatter(bpy.context, obj, ShatterOptions(pieces=10, seed=5), SliceOptions(physics=False))
        if stepped:
            done = []
            while not shatter.advance(seconds=0.0, on_cut=done.append):
                pass
            assert done == list(range(1, 10))
        else:
            shatter.advance()
        results.append([world_positions(p) for p in shatter.make_pieces(bpy.context)])
    for a, b in zip(*results):
        np.testing.assert_array_equal(a, b)


# -- the operator -------------------------------------------------------------------


class RecordingWindowManager:
    """Records what the operator asks of the window manager: progress, timers, handlers."""

    def __init__(self):
        self.calls = []

    def __getattr__(self, name):
        if name in ("progress_begin", "progress_update", "progress_end", "event_timer_remove", "modal_handler_add"):
            return lambda *args, **kwargs: self.calls.append((name, *args))
        if name == "event_timer_add":
            return lambda *args, **kwargs: self.calls.append((name, *args)) or "timer"
        raise AttributeError(name)


class RecordingContext:
    """bpy.context with a recording window manager and no viewport area (as headless)."""

    def __init__(self):
        self.window_manager = RecordingWindowManager()
        self.area = None

    def __getattr__(self, name):
        return getattr(bpy.context, name)


class StandInOperator:
    """The operator's own methods on a plain object with its properties."""

    invoke = BLADE_OT_shatter.invoke
    modal = BLADE_OT_shatter.modal
    cancel = BLADE_OT_shatter.cancel
    execute = BLADE_OT_shatter.execute
    _start = BLADE_OT_shatter._start
    _finish = BLADE_OT_shatter._finish

    def __init__(self, **properties):
        for prop in bpy.ops.blade.shatter.get_rna_type().properties:  # the registered operator's own defaults
            if prop.type not in {"POINTER", "COLLECTION"}:
                setattr(self, prop.identifier, prop.default)
        self.physics = False
        self.reports = []
        self.__dict__.update(properties)

    def slice_options(self, context) -> SliceOptions:
        return SliceOptions(physics=self.physics)

    def report(self, kinds, message) -> None:
        self.reports.append((set(kinds), message))


def event(kind: str):
    return types.SimpleNamespace(type=kind, value="PRESS", mouse_region_x=0, mouse_region_y=0)


def progress_calls(context) -> list:
    return [call for call in context.window_manager.calls if call[0].startswith("progress")]


def test_the_modal_operator_shows_progress_and_finishes(ball, monkeypatch):
    monkeypatch.setattr(timed_steps, "STEP_SECONDS", 0.0)  # one cut per timer tick
    context, operator = RecordingContext(), StandInOperator(pieces=6, seed=3)
    bpy.context.view_layer.objects.active = ball
    source_volume = world_volume(ball)
    assert operator.invoke(context, event("NONE")) == {"RUNNING_MODAL"}
    assert ("modal_handler_add", operator) in context.window_manager.calls
    assert operator.modal(context, event("MOUSEMOVE")) == {"RUNNING_MODAL"}  # only the timer works
    assert operator._shatters[0].done == 0
    results = [operator.modal(context, event("TIMER")) for _ in range(6)]
    assert results == [{"RUNNING_MODAL"}] * 5 + [{"FINISHED"}]
    assert progress_calls(context) == [
        ("progress_begin", 0, 5),
        *[("progress_update", k) for k in range(1, 6)],
        ("progress_update", 5),
        ("progress_end",),
    ]
    assert ("event_timer_remove", "timer") in context.window_manager.calls
    pieces = pieces_of("Sphere")
    check_pieces(pieces, "Sphere", source_volume, 6)
    assert set(bpy.context.selected_objects) == set(pieces)
    assert operator.reports[-1][0] == {"INFO"} and "6 pieces" in operator.reports[-1][1]


def fail_core_cut(monkeypatch, number: int, message: str) -> None:
    """Make the core's `number`-th cut of a shatter raise ValueError(message), as coincident shells once did."""
    real, calls = core_shatter.slice_mesh, []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == number:
            raise ValueError(message)
        return real(*args, **kwargs)

    monkeypatch.setattr(core_shatter, "slice_mesh", failing)


def test_the_modal_operator_reports_a_cut_that_fails_and_stops(ball, monkeypatch):
    monkeypatch.setattr(timed_steps, "STEP_SECONDS", 0.0)
    fail_core_cut(monkeypatch, 2, "coincident shells")
    context, operator = RecordingContext(), StandInOperator(pieces=6, seed=3)
    bpy.context.view_layer.objects.active = ball
    before = scene_state()
    assert operator.invoke(context, event("NONE")) == {"RUNNING_MODAL"}
    results = [operator.modal(context, event("TIMER")) for _ in range(2)]
    assert results == [{"RUNNING_MODAL"}, {"CANCELLED"}]
    assert operator.reports[-1] == ({"ERROR"}, "Sphere: coincident shells")
    assert ("event_timer_remove", "timer") in context.window_manager.calls
    assert progress_calls(context)[-1] == ("progress_end",)
    assert scene_state() == before


def shatter_under_way(ball, monkeypatch):
    """A modal shatter of `ball` into 16 pieces with physics, two cuts in: (context, operator, scene before)."""
    monkeypatch.setattr(timed_steps, "STEP_SECONDS", 0.0)
    context, operator = RecordingContext(), StandInOperator(pieces=16, seed=3, physics=True)
    bpy.context.view_layer.objects.active = ball
    before = scene_state()
    operator.invoke(context, event("NONE"))
    assert operator.modal(context, event("TIMER")) == {"RUNNING_MODAL"}
    assert operator.modal(context, event("TIMER")) == {"RUNNING_MODAL"}
    return context, operator, before


def test_escape_cancels_the_modal_operator_and_nothing_changes(ball, monkeypatch):
    context, operator, before = shatter_under_way(ball, monkeypatch)
    assert operator.modal(context, event("ESC")) == {"CANCELLED"}
    assert scene_state() == before
    assert progress_calls(context)[-1] == ("progress_end",)
    assert ("event_timer_remove", "timer") in context.window_manager.calls
    assert "cancelled after 2 of 15 cuts" in operator.reports[-1][1]


def test_blender_ending_the_modal_operator_cancels_the_shatter(ball, monkeypatch):
    context, operator, before = shatter_under_way(ball, monkeypatch)
    operator.cancel(context)  # what Blender calls when it ends the modal itself, e.g. on loading a file
    assert scene_state() == before
    assert progress_calls(context)[-1] == ("progress_end",)
    assert ("event_timer_remove", "timer") in context.window_manager.calls
    with pytest.raises(StopIteration):  # the cuts are dropped, not left to run on
        next(operator._shatters[0].steps)


def test_execute_shows_progress_too(ball):
    context, operator = RecordingContext(), StandInOperator(pieces=4, seed=3)
    bpy.context.view_layer.objects.active = ball
    assert operator.execute(context) == {"FINISHED"}
    assert progress_calls(context) == [
        ("progress_begin", 0, 3),
        *[("progress_update", k) for k in range(1, 4)],
        ("progress_end",),
    ]


def test_the_registered_operator_gives_the_pieces_of_shatter_object(add_primitive):
    positions = []
    for use_operator in (True, False):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        obj = add_primitive("cylinder", vertices=16)
        if use_operator:
            assert bpy.ops.blade.shatter(pieces=6, seed=9, jitter=0.5, physics=False) == {"FINISHED"}
            pieces = pieces_of("Cylinder")
            assert bpy.context.active_object in pieces
        else:
            pieces = shatter_object(obj, 6, seed=9, jitter=0.5, physics=False)
        positions.append({p.name: world_positions(p) for p in pieces})
    assert positions[0].keys() == positions[1].keys()
    for name, values in positions[0].items():
        np.testing.assert_array_equal(values, positions[1][name])


def test_the_registered_operator_aligns_to_the_viewport(add_primitive):
    obj = add_primitive("cube")
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    view = np.array(area.spaces.active.region_3d.view_rotation.to_matrix()) @ np.array([0.0, 0.0, -1.0])
    with bpy.context.temp_override(window=window, area=area, region=region, active_object=obj, object=obj):
        assert bpy.ops.blade.shatter(pieces=5, align_to_view=True, physics=False) == {"FINISHED"}
    for piece in pieces_of("Cube"):
        cap_slot = cap_slot_of(piece)
        for polygon in piece.data.polygons:
            if polygon.material_index == cap_slot:
                normal = np.array(piece.matrix_world.to_3x3()) @ np.array(polygon.normal)  # no scale: a rotation
                assert abs(normal @ view) < 1e-4


def test_the_registered_operator_reports_what_cannot_be_shattered(add_primitive):
    obj = add_primitive("cube")
    before = scene_state()
    with pytest.raises(RuntimeError, match="minimum piece size"):
        bpy.ops.blade.shatter(pieces=4, min_size=50.0)
    with pytest.raises(RuntimeError, match="needs a 3D viewport"):
        bpy.ops.blade.shatter(pieces=4, align_to_view=True)
    assert scene_state() == before
    assert obj.name in bpy.data.objects


def test_a_cut_that_fails_midway_is_reported_not_raised(ball, monkeypatch):
    fail_core_cut(monkeypatch, 3, "coincident shells at the third cut")
    before = scene_state()
    with bpy.context.temp_override(active_object=ball, object=ball, selected_objects=[ball]):
        # the operator's error report: from a script Blender raises it as a RuntimeError with that message
        with pytest.raises(RuntimeError, match="Sphere: coincident shells at the third cut"):
            bpy.ops.blade.shatter(pieces=6, physics=False)
    assert scene_state() == before


def test_the_modal_operator_shatters_every_selected_object_and_escape_drops_them_all(ball, add_primitive, monkeypatch):
    monkeypatch.setattr(timed_steps, "STEP_SECONDS", 0.0)
    cube = add_primitive("cube", location=(4.0, 0.0, 0.0))
    ball.select_set(True)
    cube.select_set(True)
    bpy.context.view_layer.objects.active = ball
    before = scene_state()
    context, operator = RecordingContext(), StandInOperator(pieces=4, seed=3, pattern="VORONOI")
    assert operator.invoke(context, event("NONE")) == {"RUNNING_MODAL"}
    assert progress_calls(context)[0] == ("progress_begin", 0, 8)  # four cells of each
    for _ in range(6):  # into the second object's cells
        assert operator.modal(context, event("TIMER")) == {"RUNNING_MODAL"}
    first, second = operator._shatters
    assert first.result is not None and 1 <= second.done < second.total  # the first done, the second begun
    assert operator.modal(context, event("ESC")) == {"CANCELLED"}
    assert scene_state() == before

    context, operator = RecordingContext(), StandInOperator(pieces=4, seed=3, pattern="VORONOI")
    operator.invoke(context, event("NONE"))
    results = [operator.modal(context, event("TIMER"))]
    while results[-1] == {"RUNNING_MODAL"} and len(results) < 10:  # 8 cells, and each object's finish at most
        results.append(operator.modal(context, event("TIMER")))
    assert results[-1] == {"FINISHED"}
    assert len(pieces_of("Sphere")) == 4 and len(pieces_of("Cube")) == 4
    assert set(bpy.context.selected_objects) == set(pieces_of("Sphere") + pieces_of("Cube"))
    assert "Shattered 2 objects into 8 pieces" in operator.reports[-1][1]
