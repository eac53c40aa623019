"""Slow motion in blade mode: the rigid body world's time scale eases to a target and back.

The easing is keyed on `rigidbody_world.time_scale`, one key per frame of each
ramp, so every replay and render shows the slow motion the artist saw; a
`frame_change_pre` handler also sets the world's time scale to the keyed value
of the frame about to be stepped, since Blender orders the scene's animation
and the rigid body step loosely (docs/physics.md). Entering blade mode
re-records the speed from the current frame on, like a new take.
"""

from __future__ import annotations

from collections.abc import Callable

import bpy
from bpy.app.handlers import persistent
from bpy.props import BoolProperty, FloatProperty, IntProperty, PointerProperty

from ..core.motion.time_ramp import ramp_values
from . import fcurves, live_run, motion_record, rigid_bodies
from .rigid_bodies import TIME_SCALE_PATH


class BladeSlowMotionProps(bpy.types.PropertyGroup):
    """Slow motion settings of a scene, and the state of the slow motion under way."""

    # Blender reads each property from its annotation, a call that mypy takes for no type (hence the ignores).
    enabled: BoolProperty(  # type: ignore[valid-type]
        name="Slow Motion",
        description="Slow the rigid body simulation down while blade mode is on",
        default=True,
    )
    target_scale: FloatProperty(  # type: ignore[valid-type]
        name="Slow Motion Speed",
        description="Rigid body time scale that blade mode eases to",
        default=0.1,
        min=0.01,
        max=10.0,
    )
    ramp_frames: IntProperty(  # type: ignore[valid-type]
        name="Ramp Frames",
        description="Frames the time scale takes to ease in and out of slow motion",
        default=8,
        min=1,
        max=250,
    )
    original_scale: FloatProperty(  # type: ignore[valid-type]
        name="Original Speed",
        description="The world's own time scale, eased back to when blade mode ends",
        default=1.0,
        min=0.0,
    )
    active: BoolProperty(  # type: ignore[valid-type]
        name="Active",
        description="Blade mode has slowed the simulation down and not restored it yet",
        default=False,
    )
    start_playback: BoolProperty(  # type: ignore[valid-type]
        name="Play in Blade Mode",
        description="Start playing the animation when blade mode starts, so time runs slowly",
        default=True,
    )
    begin_frame: IntProperty(  # type: ignore[valid-type]
        name="Begin Frame",
        description="Frame on which the slow motion under way began",
        default=0,
    )


def settings(scene: bpy.types.Scene) -> BladeSlowMotionProps:
    """The scene's slow motion settings."""
    return scene.blade_slow_motion  # type: ignore[attr-defined]  # registered at run time


def begin_slow_motion(scene: bpy.types.Scene) -> bool:
    """Ease the time scale from its value now to the target; False if nothing was done.

    Nothing is done when slow motion is off, already under way, or the scene
    has no rigid body world.
    """
    state = settings(scene)
    if not state.enabled or state.active or scene.rigidbody_world is None:
        return False
    frame = scene.frame_current
    state.original_scale = rigid_bodies.time_scale_at(scene, frame)
    state.begin_frame = frame
    state.active = True
    _record_ramp(scene, frame, state.original_scale, state.target_scale, state.ramp_frames)
    return True


def end_slow_motion(scene: bpy.types.Scene, settle: bool = True) -> bool:
    """Ease the time scale back to the one saved by `begin_slow_motion`; False if none was under way."""
    state = settings(scene)
    if not state.active or scene.rigidbody_world is None:
        return False
    frame = scene.frame_current
    start = rigid_bodies.time_scale_at(scene, frame)
    state.active = False
    _record_ramp(scene, frame, start, state.original_scale, state.ramp_frames, settle)
    return True


def _record_ramp(
    scene: bpy.types.Scene, frame: int, start: float, goal: float, frames: int, settle: bool = True
) -> None:
    """Key the ramp from `frame` on; with `settle`, make sure Bullet stands at `frame` under the new keys."""
    fcurves.remove_keys_after(scene, TIME_SCALE_PATH, frame)
    values = ramp_values(start, goal, frames)
    fcurves.key_values(scene, TIME_SCALE_PATH, range(frame, frame + len(values)), values, "LINEAR")
    follow_keyed_time_scale(scene)
    # The frames after this one change, so Bullet must stand at this frame, not
    # wherever a cached playback or a scrub left it: re-run only if it does not.
    if settle and not motion_record.bullet_is_live(scene):
        live_run.rerun_to(scene, frame)


def follow_keyed_time_scale(scene: bpy.types.Scene) -> None:
    """Set the world's time scale to the value keyed for the current frame, if it differs."""
    world = scene.rigidbody_world
    curve = fcurves.find_fcurve(scene, TIME_SCALE_PATH)
    if world is None or curve is None:
        return
    value = curve.evaluate(scene.frame_current)
    if abs(world.time_scale - value) > 1e-7:  # setting it marks the cache outdated: only when it changes
        world.time_scale = value


@persistent
def _follow_on_frame_change(scene: bpy.types.Scene, *_args: object) -> None:
    follow_keyed_time_scale(scene)


classes = (BladeSlowMotionProps,)
_register_classes: Callable[[], None]
_unregister_classes: Callable[[], None]
# fake-bpy-module has the factory return None, not the two functions.
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)  # type: ignore[misc]


def register() -> None:
    _register_classes()
    # A property added at run time, which the scene's type does not declare.
    bpy.types.Scene.blade_slow_motion = PointerProperty(type=BladeSlowMotionProps)  # type: ignore[attr-defined]
    bpy.app.handlers.frame_change_pre.append(_follow_on_frame_change)


def unregister() -> None:
    if _follow_on_frame_change in bpy.app.handlers.frame_change_pre:
        bpy.app.handlers.frame_change_pre.remove(_follow_on_frame_change)
    del bpy.types.Scene.blade_slow_motion  # type: ignore[attr-defined]  # added at run time
    _unregister_classes()
