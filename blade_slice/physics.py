"""Rigid bodies for the pieces of a cut, launched so that a replay shows the same cut.

What a cut at frame f does to the timeline (measured headless on bpy 4.2.23
and 5.0.1; the numbers come from this module's tests and from the probes
described in the report that introduced it):

* Collection membership cannot be keyed, so the pieces are in the rigid body
  world for the whole timeline. Hidden bodies still collide (a cube fell onto
  a hidden, kinematic box and stopped on it in both versions), so before f
  each piece is a *ghost*: kinematic, standing still where it will appear,
  and in collision collection 20 only (`GHOST_COLLECTION`), which no real
  body may use. Keyed collision collections do work: their setter marks the
  body for re-validation and the next step re-adds it to the Bullet world
  with the new collision groups.
* Parking the pieces far away instead does not work: a kinematic body is
  interpolated from its last pose to its keyed one over the substeps, so the
  jump in arrives with an enormous velocity and threw a box that touched the
  source 80 km away on replay.
* The source keeps simulating up to f, then from f+1 it is a ghost with
  "Dynamic" keyed off, so it stays frozen where it was cut and touches
  nothing. The pieces collide from the step f -> f+1 on. Bodies the cut does
  not touch follow exactly the same path as without the cut (difference 0.0).
* There is no impulse API: a piece gets its velocity from the kinematic
  ("Animated") hand-off. Its pose is keyed along the velocity for
  `kinematic_frames` frames from f, `rigid_body.kinematic` is keyed False
  after that and Bullet keeps the velocity of the last kinematic step. A body
  released after one moving kinematic step straight after the body was built
  (the cache's start frame) sometimes did not move at all on 4.2 (a race);
  two moving steps always gave the keyed speed to 0.3 % (5.98 m/s asked 6).
  A ghost piece is built at the start frame and stands still until f, so
  from f on one moving step is enough (50 runs of 50 separated at 3.98 m/s,
  4 asked, on both versions); a cut on the start frame gets one kinematic
  frame more.
* The velocity handed off is the displacement per frame over
  (frame time x time_scale) - with time_scale 0.25 a key of 1 m per frame is
  4 x 24 m/s - so the keyed displacement is scaled by the time scale of each
  step and slow motion looks slow, not weak. The kinematic path is stepped
  the way Bullet steps a free body (the velocity gains gravity, then the
  position moves), so a piece cut in mid-air keeps falling with the source's
  momentum (without it, pieces ended 9 cm above the uncut path 4 frames
  later); a piece cut on the ground sinks g x step^2 into it for that one
  step (8.5 mm at 24 fps, 0.085 mm at time scale 0.1) and settles.
* Bullet's state is not in the point cache (it stores poses only), so the
  simulation can continue only from a frame it has just stepped to. A frame
  read from the cache (a second playback, a scrub) leaves Bullet wherever it
  last stepped: changing the world there made a falling cube jump 9 m.
  `simulate_to` therefore re-runs the simulation from the cache's first
  frame, one frame at a time (jumping frames does not simulate).
  A cut re-runs it twice: to measure the source's velocity
  (`source_motion`) and again after keying the launches (`separate`),
  because keying a piece's pose after a re-run threw a box touching the
  piece 11 m on that run but not on a replay. After that the live run and a
  replay from frame 1 match exactly (0.0), also after a cached playback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import bpy
import numpy as np
from mathutils import Matrix, Quaternion, Vector

from . import mesh_io
from .core.mass import volume_and_center
from .preferences import DEFAULT_DENSITY, get_preferences

# Collision collection 20 (index 19) holds pieces that are not in play.
GHOST_COLLECTION = 19
COLLISION_COLLECTION_COUNT = 20
DEFAULT_KINEMATIC_FRAMES = 2
COLLISION_SHAPES = ("CONVEX_HULL", "MESH")
_MIN_MASS = 0.001  # Blender's own lower limit for rigid body mass


@dataclass(frozen=True)
class RigidBodySettings:
    """What a piece's rigid body gets; its mass is `density` x its volume."""

    collision_shape: str = "CONVEX_HULL"
    density: float = DEFAULT_DENSITY
    friction: float = 0.5
    restitution: float = 0.0
    linear_damping: float = 0.04
    angular_damping: float = 0.1
    use_margin: bool = False
    collision_margin: float = 0.04
    collision_collections: tuple[bool, ...] = (True,) + (False,) * (COLLISION_COLLECTION_COUNT - 1)

    def __post_init__(self) -> None:
        if self.collision_shape not in COLLISION_SHAPES:
            raise ValueError(f"collision_shape must be one of {COLLISION_SHAPES}, got {self.collision_shape!r}")
        if not (math.isfinite(self.density) and self.density > 0.0):
            raise ValueError(f"density must be a positive number of kg/m^3, got {self.density!r}")
        if len(self.collision_collections) != COLLISION_COLLECTION_COUNT:
            raise ValueError(f"collision_collections needs {COLLISION_COLLECTION_COUNT} flags")
        if self.collision_collections[GHOST_COLLECTION] or not any(self.collision_collections):
            raise ValueError(
                f"a piece needs at least one collision collection other than {GHOST_COLLECTION + 1}, "
                "which blade_slice keeps for pieces that are not in play"
            )


def settings_from_source(
    source: bpy.types.Object,
    density: float | None = None,
    collision_shape: str = "CONVEX_HULL",
    source_volume: float | None = None,
) -> RigidBodySettings:
    """The settings a piece of `source` gets: friction, bounciness, damping... of the source's body if any.

    Density is `density` if given; else, for an active rigid body source, its
    mass over its volume (`source_volume` in m^3, read from its mesh when
    None), so the pieces together weigh what it weighed; else (no body, or a
    passive one, whose mass Blender ignores) the add-on's preference.
    """
    body = source.rigid_body
    if density is None:
        active = body is not None and body.type == "ACTIVE"
        density = body.mass / _source_volume(source, source_volume) if active else get_preferences().density
    if body is None:
        return RigidBodySettings(collision_shape=collision_shape, density=density)
    return RigidBodySettings(
        collision_shape=collision_shape,
        density=density,
        friction=body.friction,
        restitution=body.restitution,
        linear_damping=body.linear_damping,
        angular_damping=body.angular_damping,
        use_margin=body.use_margin,
        collision_margin=body.collision_margin,
        collision_collections=tuple(collections_in_play(source)),
    )


def collections_in_play(obj: bpy.types.Object) -> list[bool]:
    """The collision collections `obj` collides in when in play.

    Its own, or for a piece that is still a ghost (cut again on the frame it
    was made) the ones keyed for when it takes over.
    """
    current = list(obj.rigid_body.collision_collections)
    current[GHOST_COLLECTION] = False
    if any(current):
        return current
    keyed = [False] * COLLISION_COLLECTION_COUNT
    for i in range(COLLISION_COLLECTION_COUNT):
        curve = find_fcurve(obj, "rigid_body.collision_collections", i)
        if curve is not None and len(curve.keyframe_points):
            keyed[i] = curve.keyframe_points[-1].co[1] > 0.5
    keyed[GHOST_COLLECTION] = False
    return keyed if any(keyed) else [i == 0 for i in range(COLLISION_COLLECTION_COUNT)]


def _source_volume(source: bpy.types.Object, given: float | None) -> float:
    if given is None:
        data, _ = mesh_io.read_mesh(source)
        scale = abs(float(np.linalg.det(np.array(source.matrix_world.to_3x3()))))
        given = abs(volume_and_center(data)[0]) * scale
    if not (math.isfinite(given) and given > 0.0):
        raise ValueError(f"the volume of '{source.name}' must be positive to give its density, got {given!r}")
    return given


def ensure_rigid_body_world(scene: bpy.types.Scene) -> bpy.types.RigidBodyWorld:
    """The scene's rigid body world, made if missing, with a collection for its bodies."""
    if scene.rigidbody_world is None:
        with bpy.context.temp_override(scene=scene):
            bpy.ops.rigidbody.world_add()
    world = scene.rigidbody_world
    if world.collection is None:  # world_add() leaves it empty
        world.collection = bpy.data.collections.new("RigidBodyWorld")
    return world


def make_fragment_body(
    scene: bpy.types.Scene,
    source: bpy.types.Object,
    fragment: bpy.types.Object,
    volume: float,
    options,
    *,
    source_volume: float | None = None,
    start_deactivated: bool = False,
) -> bpy.types.RigidBodyObject:
    """Make `fragment` (a mesh whose origin is its centre of mass) an active body of the scene's world.

    `options` gives `collision_shape` and `density` (None: see
    `settings_from_source`); `volume` is the fragment's in m^3. Passing the
    source's volume saves reading its mesh once per fragment.
    """
    if fragment.type != "MESH":
        raise ValueError(f"only meshes can be rigid bodies, '{fragment.name}' is a {fragment.type}")
    if not (math.isfinite(volume) and volume > 0.0):
        raise ValueError(f"the volume of '{fragment.name}' must be positive, got {volume!r}")
    settings = settings_from_source(source, options.density, options.collision_shape, source_volume)
    world = ensure_rigid_body_world(scene)
    if fragment.name not in world.collection.objects:
        world.collection.objects.link(fragment)  # this alone gives it a rigid body
    body = fragment.rigid_body
    body.type = "ACTIVE"
    body.enabled = True
    body.kinematic = False
    body.collision_shape = settings.collision_shape
    body.mass = max(settings.density * volume, _MIN_MASS)
    body.friction = settings.friction
    body.restitution = settings.restitution
    body.linear_damping = settings.linear_damping
    body.angular_damping = settings.angular_damping
    body.use_margin = settings.use_margin
    body.collision_margin = settings.collision_margin
    body.collision_collections = settings.collision_collections
    body.use_deactivation = start_deactivated  # starting asleep needs deactivation on
    body.use_start_deactivated = start_deactivated
    return body


def key_takeover(
    source: bpy.types.Object,
    fragments: Sequence[bpy.types.Object],
    scene: bpy.types.Scene,
    frame: int,
) -> None:
    """Key the pieces to take over from `source` at `frame`, so that every playback shows the cut.

    The source is shown up to frame-1 and simulates through `frame`, then it is
    a frozen ghost. Each piece is hidden before `frame`; a piece with a rigid
    body is a kinematic ghost up to `frame` and collides from frame+1 on.
    """
    _check_own_animation(source, fragments)
    _check_ghost_collection_free(scene)
    _key_switch(source, "hide_viewport", frame, True)
    _key_switch(source, "hide_render", frame, True)
    if source.rigid_body is not None:
        _key_collision_switch(source, frame + 1, to_ghost=True)
        if source.rigid_body.type == "ACTIVE":
            _key_switch(source, "rigid_body.enabled", frame + 1, False)
    for piece in fragments:
        for path in ("hide_viewport", "hide_render"):
            key_value(piece, path, frame - 1, 1.0, "CONSTANT")
            key_value(piece, path, frame, 0.0, "CONSTANT")
        if piece.rigid_body is not None:
            key_value(piece, "rigid_body.kinematic", frame, 1.0, "CONSTANT")
            _key_collision_switch(piece, frame + 1, to_ghost=False)
    scene.frame_set(scene.frame_current)  # show the keyed state now


def frame_time(scene: bpy.types.Scene) -> float:
    """Seconds per frame at the scene's frame rate."""
    return scene.render.fps_base / scene.render.fps


def time_scale_at(scene: bpy.types.Scene, frame: int) -> float:
    """The rigid body world's time scale during the step that ends at `frame` (keys honoured)."""
    world = scene.rigidbody_world
    if world is None:
        return 1.0
    curve = find_fcurve(scene, "rigidbody_world.time_scale")
    return curve.evaluate(frame) if curve is not None else world.time_scale


def simulate_to(
    scene: bpy.types.Scene,
    frame: int,
    on_frame: Callable[[int], None] | None = None,
) -> None:
    """Re-run the simulation from the cache's first frame to `frame`, one frame at a time.

    Afterwards Bullet's state is that of `frame`, whatever was cached or
    stepped before, and playing on continues the simulation from there.
    `on_frame(f)` is called after each frame is set.
    """
    world = scene.rigidbody_world
    start = world.point_cache.frame_start if world is not None else frame
    if world is not None and world.point_cache.is_baked:
        raise ValueError("the rigid body cache is baked: free the bake to cut with physics")
    if frame <= start:
        scene.frame_set(frame)
        if on_frame is not None:
            on_frame(frame)
        return
    # Any change to the world marks the cache outdated; the step to start+1
    # then frees every cached frame and rebuilds Bullet's world from scratch.
    world.time_scale = world.time_scale
    for f in range(start, frame + 1):
        scene.frame_set(f)
        if on_frame is not None:
            on_frame(f)


def measure_velocity(obj: bpy.types.Object, scene: bpy.types.Scene, frame: int) -> tuple[Vector, Vector]:
    """Linear (m/s, of the origin) and angular (rad/s, world axes) velocity of `obj` at `frame`.

    Velocities are in simulation time (displacement over frame time x the
    step's time scale), so `launch` continues the motion seamlessly. The
    simulation is re-run to `frame` (see `simulate_to`) and stays there.
    """
    return measure_velocities([obj], scene, frame)[0]


def measure_velocities(objects: Sequence[bpy.types.Object], scene: bpy.types.Scene,
                       frame: int) -> list[tuple[Vector, Vector]]:
    """`measure_velocity` for several objects with one re-run of the simulation."""
    poses: dict[int, list[Matrix]] = {}

    def record(f: int) -> None:
        if f >= frame - 2:
            poses[f] = [obj.matrix_world.copy() for obj in objects]

    world = scene.rigidbody_world
    start = world.point_cache.frame_start if world is not None else frame
    if frame > start:
        simulate_to(scene, frame, record)
    else:  # no simulation at frame: the motion is the animation's
        for f in (frame - 1, frame):
            scene.frame_set(f)
            record(f)
    last = frame_time(scene) * time_scale_at(scene, frame)
    if last <= 0.0:
        raise ValueError("the rigid body world's time scale is 0 at this frame: no velocity to measure")
    h1 = frame_time(scene) * time_scale_at(scene, frame - 1)
    return [_velocity(poses, k, frame, start, h1, last) for k in range(len(objects))]


def _velocity(poses, k: int, frame: int, start: int, h1: float, h2: float) -> tuple[Vector, Vector]:
    x1, x2 = poses[frame - 1][k].translation, poses[frame][k].translation
    if frame - 2 >= start:
        # The velocity at `frame`, not the mean over the last step, which for
        # a falling body lags by gravity x half a step (pieces ended 5 cm off
        # the uncut path): the end slope of the parabola through the last
        # three positions, whose steps may differ in slow motion.
        x0 = poses[frame - 2][k].translation
        linear = x2 * ((h1 + 2 * h2) / (h2 * (h1 + h2))) - x1 * ((h1 + h2) / (h1 * h2)) + x0 * (h2 / (h1 * (h1 + h2)))
    else:
        linear = (x2 - x1) / h2
    turn = poses[frame][k].to_quaternion() @ poses[frame - 1][k].to_quaternion().inverted()
    if turn.w < 0.0:  # the short way round
        turn.negate()
    axis, angle = turn.to_axis_angle()
    return linear, axis * (angle / h2)


def velocity_at(point: Vector, center: Vector, linear: Vector, angular: Vector) -> Vector:
    """Velocity of `point` on a rigid body moving with `linear` at `center` and turning with `angular`."""
    return linear + angular.cross(Vector(point) - Vector(center))


def _gravity(scene: bpy.types.Scene) -> Vector:
    """Acceleration of gravity on the world's bodies, as Blender's rigid body world computes it."""
    if not scene.use_gravity:
        return Vector()
    weights = scene.rigidbody_world.effector_weights
    return Vector(scene.gravity) * (weights.gravity * weights.all)


def launch(
    obj: bpy.types.Object,
    scene: bpy.types.Scene,
    frame: int,
    linear_velocity: Vector,
    angular_velocity: Vector,
    kinematic_frames: int = DEFAULT_KINEMATIC_FRAMES,
) -> None:
    """Key `obj` to leave its current pose at `frame` with these velocities (simulation time).

    Its pose is keyed along the motion for `kinematic_frames` frames from
    `frame` and the body is released after them. Keying a piece's pose after
    the simulation was run to `frame` threw a box touching it 11 m on the
    live run only, so run `simulate_to(scene, frame)` after the last launch
    (`separate` does all of it in order).
    """
    body = obj.rigid_body
    if body is None:
        raise ValueError(f"'{obj.name}' has no rigid body to launch")
    if obj.parent is not None:
        raise ValueError(f"'{obj.name}' has a parent: a rigid body piece must not")
    if any(obj.delta_location) or obj.delta_rotation_quaternion != Quaternion() or any(obj.delta_rotation_euler):
        raise ValueError(f"'{obj.name}' has delta transforms: a rigid body piece must not")
    if kinematic_frames < 2:
        raise ValueError(f"the hand-off needs at least 2 kinematic frames, got {kinematic_frames}")
    cache = scene.rigidbody_world.point_cache
    if frame <= cache.frame_start:
        kinematic_frames += 1  # the body is built on this frame: one more step
    release = frame + kinematic_frames
    if release > cache.frame_end:
        raise ValueError(
            f"the hand-off ends at frame {release}, after the rigid body cache's last frame {cache.frame_end}"
        )
    velocity, angular = Vector(linear_velocity), Vector(angular_velocity)
    location, rotation, scale = obj.matrix_world.decompose()
    gravity = _gravity(scene)
    spin = angular.length
    elapsed = 0.0
    previous: Quaternion | Vector | None = None
    for k in range(kinematic_frames):
        if k:  # step like Bullet does: velocity gains gravity, then position moves
            step = frame_time(scene) * time_scale_at(scene, frame + k)
            velocity += gravity * step
            location += velocity * step
            elapsed += step
        turn = Quaternion(angular / spin, spin * elapsed) if spin > 0.0 else Quaternion()
        previous = _key_pose(obj, frame + k, Matrix.LocRotScale(location, turn @ rotation, scale), previous)
    key_value(obj, "rigid_body.kinematic", release - 1, 1.0, "CONSTANT")
    key_value(obj, "rigid_body.kinematic", release, 0.0, "CONSTANT")


def handoff_problem(scene: bpy.types.Scene, kinematic_frames: int = DEFAULT_KINEMATIC_FRAMES) -> str | None:
    """Why pieces cut at the current frame could not be launched, or None when they can.

    Checked before anything is made or keyed, so a cut that cannot work
    leaves the scene as it was.
    """
    world = scene.rigidbody_world
    if world is None:
        return None  # a new world's cache covers the scene's default range
    cache = world.point_cache
    if cache.is_baked:
        return "the rigid body cache is baked: free the bake to cut with physics"
    frame = scene.frame_current
    release = frame + kinematic_frames + (1 if frame <= cache.frame_start else 0)
    if release > cache.frame_end:
        return (f"frame {frame} is too close to the end of the rigid body cache (frame {cache.frame_end}) "
                "for the pieces to be launched")
    return None


@dataclass(frozen=True)
class SourceMotion:
    """How a source moved at the frame it was cut (simulation time, world axes)."""

    frame: int
    linear: Vector  # m/s, of its origin
    angular: Vector  # rad/s, about its origin
    origin: Vector


def source_motion(source: bpy.types.Object, scene: bpy.types.Scene) -> SourceMotion:
    """The motion of `source` at the current frame, for `separate` (see `measure_velocity`)."""
    return source_motions([source], scene)[0]


def source_motions(sources: Sequence[bpy.types.Object], scene: bpy.types.Scene) -> list[SourceMotion]:
    """`source_motion` of several sources (one stroke's targets) with one re-run of the simulation."""
    frame = scene.frame_current
    velocities = measure_velocities(sources, scene, frame)
    return [SourceMotion(frame, linear, angular, source.matrix_world.translation.copy())
            for source, (linear, angular) in zip(sources, velocities)]


def separate(
    scene: bpy.types.Scene,
    source: bpy.types.Object,
    pieces: Sequence[tuple[bpy.types.Object, float]],
    normal: Vector,
    speed: float,
    motion: SourceMotion | None = None,
    kinematic_frames: int = DEFAULT_KINEMATIC_FRAMES,
    settle: bool = True,
) -> None:
    """Let `pieces` take over from `source`, moving as it did and apart along `normal`.

    Each piece (origin at its centre of mass, at its place on the source)
    comes with a side, +1 or -1: it leaves at `speed` m/s along side x
    `normal` on top of the source's motion (`motion`, measured now if None).
    Pieces without a rigid body are only shown from the cut's frame on.
    Afterwards the simulation stands at that frame, ready to play on; with
    `settle=False` the caller runs `simulate_to` once after several separations.
    """
    frame = scene.frame_current if motion is None else motion.frame
    key_takeover(source, [piece for piece, _ in pieces], scene, frame)
    if motion is None:
        motion = source_motion(source, scene)
    direction = Vector(normal).normalized()
    for piece, side in pieces:
        if piece.rigid_body is not None:
            carried = velocity_at(piece.matrix_world.translation, motion.origin, motion.linear, motion.angular)
            launch(piece, scene, frame, carried + direction * (speed * side), motion.angular, kinematic_frames)
    if settle:
        simulate_to(scene, frame)


# --- keys ---------------------------------------------------------------


def find_fcurve(id_data: bpy.types.ID, data_path: str, index: int = 0) -> bpy.types.FCurve | None:
    """The F-curve animating `data_path[index]` of `id_data`, on Blender 4.2 and 5.x alike."""
    anim = id_data.animation_data
    if anim is None or anim.action is None:
        return None
    if hasattr(anim, "action_slot"):  # slotted actions, Blender 4.4+
        from bpy_extras import anim_utils

        if anim.action_slot is None:
            return None
        bag = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)
        return None if bag is None else bag.fcurves.find(data_path, index=index)
    return anim.action.fcurves.find(data_path, index=index)


def remove_keys_after(id_data: bpy.types.ID, data_path: str, frame: int, index: int = 0) -> None:
    """Delete the keys of `data_path[index]` on frames after `frame`."""
    curve = find_fcurve(id_data, data_path, index)
    if curve is None:
        return
    for point in reversed(curve.keyframe_points):
        if point.co.x > frame:
            curve.keyframe_points.remove(point)
    curve.update()


def key_value(
    id_data: bpy.types.ID,
    data_path: str,
    frame: int,
    value: float,
    interpolation: str,
    index: int | None = None,
) -> None:
    """Key `data_path` (element `index` of an array) to `value` at `frame`, without setting the property.

    Going through the F-curve keeps the property's update function (which
    for rigid body settings touches the Bullet body at once) out of it.
    """
    curve = find_fcurve(id_data, data_path, 0 if index is None else index)
    if curve is None:  # let Blender make the curve (and the action) with a first key
        id_data.keyframe_insert(data_path, index=-1 if index is None else index, frame=frame)
        curve = find_fcurve(id_data, data_path, 0 if index is None else index)
    point = curve.keyframe_points.insert(frame, value)
    point.interpolation = interpolation



def _current_value(id_data: bpy.types.ID, data_path: str, index: int | None) -> float:
    owner_path, _, name = data_path.rpartition(".")
    owner = id_data.path_resolve(owner_path) if owner_path else id_data
    value = getattr(owner, name)
    return float(value if index is None else value[index])


def _key_switch(id_data: bpy.types.ID, data_path: str, frame: int, value: float, index: int | None = None) -> None:
    """Keep the value the property had at frame-1 until then and switch to `value` at `frame`."""
    curve = find_fcurve(id_data, data_path, 0 if index is None else index)
    before = curve.evaluate(frame - 1) if curve is not None else _current_value(id_data, data_path, index)
    key_value(id_data, data_path, frame - 1, before, "CONSTANT", index)
    key_value(id_data, data_path, frame, float(value), "CONSTANT", index)


def _key_collision_switch(obj: bpy.types.Object, frame: int, to_ghost: bool) -> None:
    """Switch `obj` between its own collision collections and the ghost one at `frame`."""
    own = collections_in_play(obj)
    ghost = [i == GHOST_COLLECTION for i in range(COLLISION_COLLECTION_COUNT)]
    before, after = (own, ghost) if to_ghost else (ghost, own)
    for i in range(COLLISION_COLLECTION_COUNT):
        if before[i] != after[i]:
            key_value(obj, "rigid_body.collision_collections", frame - 1, float(before[i]), "CONSTANT", i)
            key_value(obj, "rigid_body.collision_collections", frame, float(after[i]), "CONSTANT", i)


def _key_pose(
    obj: bpy.types.Object,
    frame: int,
    pose: Matrix,
    previous: Quaternion | Vector | None,
) -> Quaternion | Vector:
    """Key location and rotation (in the object's rotation mode) of `pose`; returns the rotation keyed.

    The object has no parent and no delta transforms, so its channels are the
    pose's own and go straight into the F-curves.
    """
    location, quaternion, _scale = pose.decompose()
    for i in range(3):
        key_value(obj, "location", frame, location[i], "LINEAR", i)
    if obj.rotation_mode == "QUATERNION":
        path, rotation = "rotation_quaternion", quaternion
        if previous is not None and rotation.dot(previous) < 0.0:
            rotation.negate()  # no half-turn the long way between keys
    elif obj.rotation_mode == "AXIS_ANGLE":
        axis, angle = quaternion.to_axis_angle()
        path, rotation = "rotation_axis_angle", Vector((angle, *axis))
    else:
        compatible = () if previous is None else (previous,)  # no flips between keys
        path, rotation = "rotation_euler", quaternion.to_euler(obj.rotation_mode, *compatible)
    for i, value in enumerate(rotation):
        key_value(obj, path, frame, value, "LINEAR", i)
    return rotation


# --- checks -------------------------------------------------------------


def _check_own_animation(source: bpy.types.Object, fragments: Iterable[bpy.types.Object]) -> None:
    action = source.animation_data.action if source.animation_data else None
    for piece in fragments:
        if piece is source:
            raise ValueError(f"'{source.name}' cannot be a piece of itself")
        if action is not None and piece.animation_data is not None and piece.animation_data.action == action:
            raise ValueError(f"piece '{piece.name}' shares its action with '{source.name}': give it its own")


def _check_ghost_collection_free(scene: bpy.types.Scene) -> None:
    world = scene.rigidbody_world
    if world is None or world.collection is None:
        return
    for body in world.collection.all_objects:
        groups = body.rigid_body.collision_collections if body.rigid_body else ()
        if groups and groups[GHOST_COLLECTION] and sum(groups) > 1:
            raise ValueError(
                f"'{body.name}' uses collision collection {GHOST_COLLECTION + 1}, which blade_slice keeps "
                "for pieces that are not in play: move it to another collection"
            )
