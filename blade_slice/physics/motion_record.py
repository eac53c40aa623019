"""Poses recorded as frames are shown, so a cut knows how its source moves without re-running anything.

Two frame-change handlers keep, per scene, the last three consecutive frames'
world matrices of every rigid body, and whether Bullet itself stands at the
frame shown ("live"): a frame that Bullet stepped adds one to the point
cache's frame count, a frame read back from the cache does not (see
docs/physics.md). Only objects outside the record (animated objects that are
no rigid body, or a scene played before the add-on was on) cost a look back:
the two frames before are read from the cache and the animation.
"""

from __future__ import annotations

import re
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ..core.motion.ballistics import fit_velocity, quat_from_matrix
from .rigid_bodies import step_times

POSES_KEPT = 3
Poses = tuple[int, dict[str, np.ndarray]]  # (frame, {object name: 4x4 world matrix})


@dataclass
class _SceneRecord:
    poses: deque[Poses] = field(default_factory=lambda: deque(maxlen=POSES_KEPT))
    live_frame: int | None = None
    cached_before: int = 0


_records: dict[str, _SceneRecord] = {}


def _record(scene: bpy.types.Scene) -> _SceneRecord:
    return _records.setdefault(scene.name, _SceneRecord())


def cached_frame_count(world: bpy.types.RigidBodyWorld) -> int:
    """How many frames the point cache holds: the number its info line starts with."""
    match = re.match(r"\s*(\d+)", world.point_cache.info)
    return int(match.group(1)) if match else 0


@persistent
def _before_frame_change(scene: bpy.types.Scene, *_args: object) -> None:
    world = scene.rigidbody_world
    if world is not None:
        _record(scene).cached_before = cached_frame_count(world)


@persistent
def _after_frame_change(scene: bpy.types.Scene, *_args: object) -> None:
    world = scene.rigidbody_world
    if world is None or world.collection is None:
        return
    record = _record(scene)
    frame = scene.frame_current
    if frame <= world.point_cache.frame_start or cached_frame_count(world) > record.cached_before:
        record.live_frame = frame
    if record.poses and record.poses[-1][0] == frame:  # the same frame again: its poses replace the last
        record.poses.pop()
    if record.poses and record.poses[-1][0] != frame - 1:
        record.poses.clear()
    objects = world.collection.all_objects
    matrices = np.empty((len(objects), 4, 4), dtype=np.float32)
    objects.foreach_get("matrix_world", matrices.ravel())
    # foreach_get gives each matrix column by column
    record.poses.append((frame, dict(zip((obj.name for obj in objects), matrices.transpose(0, 2, 1)))))


def bullet_is_live(scene: bpy.types.Scene) -> bool:
    """Whether Bullet stands at the frame shown, so the simulation can go on from it without a re-run."""
    world = scene.rigidbody_world
    if world is None or scene.frame_current <= world.point_cache.frame_start:
        return True
    return _record(scene).live_frame == scene.frame_current


def live_frame(scene: bpy.types.Scene) -> int | None:
    """The last frame Bullet stepped to, as far as the record knows (None: not since the file was loaded)."""
    return _record(scene).live_frame


def mark_live(scene: bpy.types.Scene) -> None:
    """Say that Bullet stands at the frame shown: the simulation was just run up to it, frame by frame.

    (A world without bodies adds no frames to its cache, so stepping it is not seen otherwise.)
    """
    _record(scene).live_frame = scene.frame_current


@dataclass(frozen=True)
class Motion:
    """How an object moves at `frame` (simulation time, world axes)."""

    frame: int
    linear: np.ndarray  # m/s, of its origin
    angular: np.ndarray  # rad/s
    origin: np.ndarray


def recorded_motions(objects: Sequence[bpy.types.Object], scene: bpy.types.Scene) -> list[Motion | None]:
    """The motion of each object at the current frame from the record; None where it has too few poses."""
    frame = scene.frame_current
    poses = _record(scene).poses  # consecutive frames, the last one shown last
    if not poses or poses[-1][0] != frame:
        return [None] * len(objects)
    motions: list[Motion | None] = []
    for obj in objects:
        matrices = [names.get(obj.name) for _, names in poses]
        while matrices and matrices[0] is None:
            matrices.pop(0)
        if len(matrices) < 2 or any(m is None for m in matrices):
            motions.append(None)
            continue
        motions.append(_fit(scene, frame, np.array(matrices, dtype=np.float64)))
    return motions


def motions_looking_back(objects: Sequence[bpy.types.Object], scene: bpy.types.Scene) -> list[Motion]:
    """The motion of each object at the current frame from the poses of the frames before it.

    The two frames before are shown again (read from the cache, evaluated from
    the animation) and then the current one; nothing is simulated.
    """
    frame = scene.frame_current
    start = scene.rigidbody_world.point_cache.frame_start if scene.rigidbody_world else scene.frame_start
    frames = [f for f in (frame - 2, frame - 1) if f >= start] + [frame]
    if len(frames) == 1:
        frames = [frame - 1, frame]  # at the start nothing simulates: the motion is the animation's
    taken = []
    for f in frames:
        scene.frame_set(f)
        taken.append([np.array(obj.matrix_world, dtype=np.float64) for obj in objects])
    return [_fit(scene, frame, np.array([poses[k] for poses in taken])) for k in range(len(objects))]


def _fit(scene: bpy.types.Scene, frame: int, matrices: np.ndarray) -> Motion:
    steps = step_times(scene, frame - len(matrices) + 2, frame)
    if (steps <= 0.0).any():
        return Motion(frame, np.zeros(3), np.zeros(3), matrices[-1][:3, 3].copy())
    linear, angular = fit_velocity(matrices[:, :3, 3], np.array([quat_from_matrix(m) for m in matrices]), steps)
    return Motion(frame, linear, angular, matrices[-1][:3, 3].copy())


@persistent
def _forget_on_load(*_args: object) -> None:
    _records.clear()  # records are by scene name: a loaded file's scenes are others


def register() -> None:
    bpy.app.handlers.frame_change_pre.append(_before_frame_change)
    bpy.app.handlers.frame_change_post.append(_after_frame_change)
    bpy.app.handlers.load_post.append(_forget_on_load)


def unregister() -> None:
    for handlers, handler in (
        (bpy.app.handlers.frame_change_pre, _before_frame_change),
        (bpy.app.handlers.frame_change_post, _after_frame_change),
        (bpy.app.handlers.load_post, _forget_on_load),
    ):
        if handler in handlers:
            handlers.remove(handler)
    _records.clear()
