"""Slow motion in blade mode: the rigid body world's time scale eases to a target and back.

The easing is recorded as keys on `rigidbody_world.time_scale`, one per frame
of each ramp, instead of being set by a frame-change handler. Measured on
bpy 4.2.23 and 5.0.1: setting `time_scale` from a `frame_change_pre` handler
marks the point cache outdated, and after scrubbing back into the ramp and
playing on, a falling cube jumped 1.59 m, because Blender then simulates on
from wherever Bullet last stepped. With the time scale keyed instead, the
same replay and scrub matched the first run exactly and the cache stayed
valid. Keys also make a replay or a render show the slow motion the artist
saw, and let the pieces' keyed flights read the time scale of the frames to come.

Blender orders the scene's animation and the rigid body step loosely: now
and then a step uses the time scale keyed for the frame before (a falling
box keyed from 1.0 down to 0.1 ended 14-17 cm off in 2 runs of 40 on 4.2;
on 5.0 it showed once in 25 runs, 5 cm). Slow motion inherits that from keyed
speeds; a handler would not have it but breaks the cache, which is worse.

Entering blade mode re-records the speed from the current frame on: keys of
the time scale after that frame are replaced by the ramp, like a new take.
"""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, FloatProperty, IntProperty, PointerProperty

from ..core.motion.time_ramp import ramp_values
from . import fcurves, motion_record, rigid_bodies
from .rigid_bodies import TIME_SCALE_PATH


class BladeSlowMotionProps(bpy.types.PropertyGroup):
    """Slow motion settings of a scene, and the state of the slow motion under way."""

    enabled: BoolProperty(
        name="Slow Motion",
        description="Slow the rigid body simulation down while blade mode is on",
        default=True,
    )
    target_scale: FloatProperty(
        name="Slow Motion Speed",
        description="Rigid body time scale that blade mode eases to",
        default=0.1,
        min=0.01,
        max=10.0,
    )
    ramp_frames: IntProperty(
        name="Ramp Frames",
        description="Frames the time scale takes to ease in and out of slow motion",
        default=8,
        min=1,
        max=250,
    )
    original_scale: FloatProperty(
        name="Original Speed",
        description="The world's own time scale, eased back to when blade mode ends",
        default=1.0,
        min=0.0,
    )
    active: BoolProperty(
        name="Active",
        description="Blade mode has slowed the simulation down and not restored it yet",
        default=False,
    )
    start_playback: BoolProperty(
        name="Play in Blade Mode",
        description="Start playing the animation when blade mode starts, so time runs slowly",
        default=True,
    )
    begin_frame: IntProperty(
        name="Begin Frame",
        description="Frame on which the slow motion under way began",
        default=0,
    )


def settings(scene: bpy.types.Scene) -> BladeSlowMotionProps:
    """The scene's slow motion settings."""
    return scene.blade_slow_motion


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
    # The frames after this one change, so Bullet must stand at this frame, not
    # wherever a cached playback or a scrub left it: re-run only if it does not.
    if settle and not motion_record.bullet_is_live(scene):
        rigid_bodies.simulate_to(scene, frame)


classes = (BladeSlowMotionProps,)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register_classes()
    bpy.types.Scene.blade_slow_motion = PointerProperty(type=BladeSlowMotionProps)


def unregister() -> None:
    del bpy.types.Scene.blade_slow_motion
    _unregister_classes()
