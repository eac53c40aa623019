"""Cut pieces join the rigid body simulation on the cut's frame, through a kinematic hand-off.

There is no impulse API: a body gets a velocity from its last kinematic step.
At a cut on frame F, with Bullet standing at F, every piece becomes a body at
once and everything that follows is keyed, so a replay from the first frame
steps exactly as the live run did (docs/physics.md has the measurements):

* up to F+1 the piece is a kinematic ghost (collision collection 20), parked
  one step of its launch velocity back from the pose it was cut at, hidden
  before F. Bullet meets it first on the step to F+1, and a body new to
  Bullet does not follow its keys on that step: standing still there, it
  steps the same live and in a replay, and its collision helpers are placed
  around it where it stands;
* F+2: it collides, and a kinematic step moves it onto the pose it was cut
  at, at its launch velocity: it starts inside nothing the source was not in;
* F+3: dynamic, with that velocity.

The source is hidden from F, and is a disabled ghost from F+1.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import bpy
import numpy as np

from ..core.motion.ballistics import (
    quat_from_matrix,
    quat_from_rotation_vector,
    quat_multiply,
    separation_speeds,
    velocity_at,
)
from . import collision_shapes, fcurves, live_run, motion_record, rigid_bodies
from .collision_shapes import ORPHAN_COLLECTION as GHOST_COLLECTION
from .motion_record import Motion
from .rigid_bodies import COLLISION_COLLECTION_COUNT, RigidBodyOptions

FLIGHT_KEY = "blade_slice_flight"  # on a piece: the frame it was cut on and its launch velocity
SOLID_STEPS = 2  # a piece collides from the cut's frame + this
RELEASE_STEPS = 3  # and is dynamic from the cut's frame + this
HIDE_PATHS = ("hide_viewport", "hide_render")


@dataclass(frozen=True)
class Launch:
    """How a piece cut on `frame` leaves (simulation time, world axes)."""

    frame: int
    velocity: np.ndarray
    angular: np.ndarray

    def as_dict(self) -> dict[str, int | list[float]]:
        return {"frame": self.frame, "velocity": self.velocity.tolist(), "angular": self.angular.tolist()}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> Launch:
        return cls(
            int(values["frame"]),
            np.array(values["velocity"], dtype=np.float64),
            np.array(values["angular"], dtype=np.float64),
        )


@dataclass(frozen=True)
class Piece:
    """A new object to launch: which side of the cut it is on (+1 or -1), its mass and what the cut knows of
    its shape, if anything."""

    obj: bpy.types.Object
    side: float
    mass: float
    known: collision_shapes.KnownShape | None = None


def release_frame(frame: int) -> int:
    """The frame a piece cut on `frame` turns dynamic."""
    return frame + RELEASE_STEPS


def check_world(scene: bpy.types.Scene) -> None:
    """Raise ValueError naming why pieces cannot join the simulation now; checked before anything is made."""
    world = scene.rigidbody_world
    if world is None:
        return
    if world.point_cache.is_baked and not live_run.is_kept(scene):
        raise ValueError("the rigid body cache is baked: free the bake to cut with physics")
    for body in world.collection.all_objects if world.collection else ():
        groups = body.rigid_body.collision_collections if body.rigid_body else ()
        if groups and groups[GHOST_COLLECTION] and sum(groups) > 1:
            raise ValueError(
                f"'{body.name}' uses collision collection {GHOST_COLLECTION + 1}, which blade_slice keeps "
                "for pieces that are not in play: move it to another collection"
            )


NEW_WORLD_START = 1  # the first frame of the cache of a world `bpy.ops.rigidbody.world_add` makes


def make_live(scene: bpy.types.Scene) -> None:
    """Make Bullet stand at the frame shown, re-running the simulation only if it does not (a scrub, a reload).

    A cut after the cache's first frame keeps the run from then on (`live_run`):
    replays show it as it plays. Pieces that join before Bullet's first step
    replay as they play anyway, so a cut there leaves the cache Blender's.
    """
    world = scene.rigidbody_world
    if world is not None and not motion_record.bullet_is_live(scene):
        live_run.rerun_to(scene, scene.frame_current)
    start = world.point_cache.frame_start if world is not None else NEW_WORLD_START
    if scene.frame_current > start or live_run.is_kept(scene):
        live_run.keep(scene)


def launch_pieces(
    scene: bpy.types.Scene,
    source: bpy.types.Object,
    pieces: list[Piece],
    normal: Sequence[float] | np.ndarray,
    speed: float,
    motion: Motion,
    options: RigidBodyOptions,
) -> str | None:
    """Make the pieces of `source` bodies that leave from the current frame; returns a note for the user, if any.

    Each piece (a new object, origin at its centre of mass) keeps the source's
    motion and gets its share of an equal and opposite separation impulse along
    `normal`: the two sides part at `speed`. Bullet must stand at this frame
    (`make_live`).
    """
    frame = scene.frame_current
    normal = np.asarray(normal, dtype=np.float64)
    normal = normal / np.linalg.norm(normal)
    gains = separation_speeds(
        np.array([piece.mass for piece in pieces]), np.array([piece.side for piece in pieces]), speed
    )
    world = scene.rigidbody_world
    if world is None:
        # Bullet builds its world only when the simulation runs from its first frame: run the new,
        # empty world to this frame before the pieces join it.
        world = rigid_bodies.ensure_rigid_body_world(scene)
        rigid_bodies.simulate_to(scene, frame)
        motion_record.mark_live(scene)
    step = float(rigid_bodies.step_times(scene, frame + SOLID_STEPS, frame + SOLID_STEPS)[0])
    start = world.point_cache.frame_start
    for piece, gain in zip(pieces, gains):
        obj = piece.obj
        matrix = np.array(obj.matrix_world, dtype=np.float64)
        center = matrix[:3, 3]
        launch = Launch(
            frame,
            velocity_at(center, motion.origin, motion.linear, motion.angular) + normal * gain,
            np.asarray(motion.angular, dtype=np.float64),
        )
        obj[FLIGHT_KEY] = launch.as_dict()
        rigid_bodies.make_fragment_body(
            scene,
            obj,
            piece.mass,
            options,
            place=False,
            known=piece.known,
        )
        _key_launch(obj, launch, center, quat_from_matrix(matrix), step, start)
    _retire_source(source, frame)
    for obj in [piece.obj for piece in pieces] + [source]:
        obj.update_tag(refresh={"TIME"})  # the keyed state of this frame, evaluated with the helpers:
    collision_shapes.place_helpers(scene)
    return _release_note(scene, frame)


def _key_launch(
    obj: bpy.types.Object, launch: Launch, center: np.ndarray, quaternion: np.ndarray, step: float, start: int
) -> None:
    frame = launch.frame
    obj.rotation_mode = "QUATERNION"
    back = quat_multiply(quat_from_rotation_vector(-launch.angular * step), quaternion)
    if float(np.dot(back, quaternion)) < 0.0:
        back = -back
    frames = [min(start, frame), frame + 1, frame + 2]
    locations = np.array([center - launch.velocity * step, center - launch.velocity * step, center])
    quaternions = np.array([back, back, quaternion])
    release = release_frame(frame)
    body = collision_shapes.body_of(obj)
    keys = [fcurves.CurveKeys("location", frames, locations[:, i], "LINEAR", i) for i in range(3)]
    keys += [fcurves.CurveKeys("rotation_quaternion", frames, quaternions[:, i], "LINEAR", i) for i in range(4)]
    keys.append(fcurves.CurveKeys("rigid_body.kinematic", [release - 1, release], [1.0, 0.0], "CONSTANT"))
    keys += _collision_keys(frame + SOLID_STEPS, body.collision_collections[:])
    keys += [fcurves.CurveKeys(path, [frame - 1, frame], [1.0, 0.0], "CONSTANT") for path in HIDE_PATHS]
    fcurves.key_curves(obj, keys)
    body.kinematic = True
    body.collision_collections = _ghost_flags()


def _retire_source(source: bpy.types.Object, frame: int) -> None:
    """Hide the source from `frame` on; a body leaves the simulation on the next step."""
    fcurves.ensure_own_action(source)
    keys = [fcurves.switch_keys(source, path, frame, 1.0, for_good=True) for path in HIDE_PATHS]
    if source.rigid_body is not None:
        # A piece cut before it collides has keys to come: they go (for_good), it stays out of play.
        flags = source.rigid_body.collision_collections
        path = "rigid_body.collision_collections"
        curves = fcurves.fcurves_of(source)
        for i, ghost in enumerate(_ghost_flags()):
            if flags[i] == ghost and (curves is None or curves.find(path, index=i) is None):
                continue
            keys.append(fcurves.switch_keys(source, path, frame + 1, float(ghost), i, for_good=True))
        keys.append(fcurves.switch_keys(source, "rigid_body.enabled", frame + 1, 0.0, for_good=True))
    fcurves.key_curves(source, keys)


def _ghost_flags() -> list[bool]:
    return [i == GHOST_COLLECTION for i in range(COLLISION_COLLECTION_COUNT)]


def _collision_keys(frame: int, own: Sequence[bool]) -> list[fcurves.CurveKeys]:
    """The keys that switch a ghost to its own collision collections `own` at `frame`."""
    return [
        fcurves.CurveKeys(
            "rigid_body.collision_collections", [frame - 1, frame], [float(ghost), float(mine)], "CONSTANT", i
        )
        for i, (ghost, mine) in enumerate(zip(_ghost_flags(), own))
        if ghost != mine
    ]


def _release_note(scene: bpy.types.Scene, frame: int) -> str | None:
    """Grow the cache to cover the release; say when the release falls after the scene's end."""
    release = release_frame(frame)
    world = scene.rigidbody_world
    if world is None:
        return None
    cache = world.point_cache
    notes = []
    if release > cache.frame_end:
        cache.frame_end = release
        notes.append(f"the rigid body cache now ends at frame {release}, to cover the pieces' release")
    if release > scene.frame_end:
        notes.append(
            f"pieces cut on frame {frame} turn dynamic on frame {release}, after the scene's end "
            f"({scene.frame_end}): they fall only if the scene plays on that far"
        )
    return "; ".join(notes) or None


def launch_motion(obj: bpy.types.Object, scene: bpy.types.Scene) -> Motion | None:
    """How a piece moves around its release, from its launch (None once the pose record knows better).

    Until it turns dynamic a piece is driven by its keys: its motion is its
    launch. On the release frame the record still holds kinematic poses, so
    the launch plus one step of gravity stands in for it.
    """
    values = obj.get(FLIGHT_KEY)
    if values is None:
        return None
    launch = Launch.from_dict(values)
    frame = scene.frame_current
    release = release_frame(launch.frame)
    if frame > release:
        return None
    velocity = launch.velocity
    if frame == release:
        velocity = velocity + rigid_bodies.gravity(scene) * float(rigid_bodies.step_times(scene, frame, frame)[0])
    origin = np.array(obj.matrix_world.translation, dtype=np.float64)
    return Motion(frame, velocity, launch.angular, origin)


def source_motions(sources: Sequence[bpy.types.Object], scene: bpy.types.Scene) -> list[Motion]:
    """How each source moves at the current frame, found without re-running the simulation.

    A piece not yet dynamic knows its motion from its launch; a rigid body's
    comes from the poses recorded as frames were shown; an object that can
    move otherwise (an animation, a parent, constraints) is looked back on;
    anything else stands still.
    """
    frame = scene.frame_current
    recorded = motion_record.recorded_motions(sources, scene)
    motions: list[Motion | None] = []
    for source, motion in zip(sources, recorded):
        launched = launch_motion(source, scene)
        if launched is not None:
            motion = launched
        elif motion is None and not _can_move(source):
            origin = np.array(source.matrix_world.translation, dtype=np.float64)
            motion = Motion(frame, np.zeros(3), np.zeros(3), origin)
        motions.append(motion)
    missing = [k for k, motion in enumerate(motions) if motion is None]
    if missing:
        for k, motion in zip(missing, motion_record.motions_looking_back([sources[k] for k in missing], scene)):
            motions[k] = motion
    return cast(list[Motion], motions)  # every gap is filled


def _can_move(obj: bpy.types.Object) -> bool:
    link: bpy.types.Object | None = obj
    while link is not None:
        if link.rigid_body is not None or link.animation_data is not None or link.constraints:
            return True
        link = link.parent
    return False
