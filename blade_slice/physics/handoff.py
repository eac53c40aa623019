"""Cut pieces on keyed free flights, handed to Bullet once, when blade mode ends.

A cut with physics does not touch the rigid body world (any change to it, even
a key on one of its bodies, disturbs the live simulation, and Bullet's state
cannot be restored without re-running from the first frame). Instead:

* each piece is a plain object riding a keyed free flight from the cut's frame,
  the source's motion plus its share of the separation impulse, stepped as
  Bullet steps a free body (`core.ballistics.free_flight`);
* a source that is a rigid body is only hidden (`hide_set`, which the
  simulation does not see) and keeps simulating unseen, as if uncut; a source
  that is not a body gets its visibility keyed at once;
* `hand_over` ends that state: every piece becomes a rigid body that is a
  kinematic ghost (collision collection 20) until the hand-over frame and
  takes over from the source after it, keyed so that every playback shows the
  same; then the simulation is re-run once to the hand-over frame.

docs/physics.md has the measurements behind this.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ..core.motion.ballistics import (
    Flight,
    continuous_quaternions,
    free_flight,
    quat_from_matrix,
    resting_on_floor,
    separation_speeds,
    velocity_at,
)
from . import collision_shapes, fcurves, motion_record, rigid_bodies
from .motion_record import Motion
from .rigid_bodies import COLLISION_COLLECTION_COUNT, GHOST_COLLECTION, RigidBodyOptions

FLIGHT_KEY = "blade_slice_flight"  # on a piece riding its keyed flight: where and how it left
HIDDEN_FROM_KEY = "blade_slice_hidden_from"  # on a body source hidden until the hand-over: the cut's frame
MASS_KEY = "blade_slice_mass"  # on a piece in flight: the mass its body will get
REST_SPEED = 0.5  # m/s: a source slower than this stood on something, and its pieces keep to its floor
KINEMATIC_FRAMES = 2  # keyed steps before release (one moving step is enough for a ghost built at the start)


@dataclass(frozen=True)
class Launch:
    """Where a piece leaves from at `frame` and how it moves then (simulation time, world axes)."""

    frame: int
    location: np.ndarray
    quaternion: np.ndarray
    velocity: np.ndarray
    angular: np.ndarray
    floor: float | None = None  # world z the piece's source stood on, if it stood still
    depth: float = 0.0  # how far below its centre the piece reaches, at the launch

    def as_dict(self) -> dict:
        values = {
            "frame": self.frame,
            "location": self.location.tolist(),
            "quaternion": self.quaternion.tolist(),
            "velocity": self.velocity.tolist(),
            "angular": self.angular.tolist(),
            "depth": self.depth,
        }
        if self.floor is not None:
            values["floor"] = self.floor
        return values

    @classmethod
    def from_dict(cls, values) -> Launch:
        arrays = (np.array(values[key], dtype=np.float64) for key in ("location", "quaternion", "velocity", "angular"))
        return cls(int(values["frame"]), *arrays, values.get("floor"), float(values["depth"]))


@dataclass(frozen=True)
class Piece:
    """A new object to launch: which side of the cut it is on (+1 or -1), its mass, how deep it reaches."""

    obj: bpy.types.Object
    side: float
    mass: float
    depth: float = 0.0


def is_in_flight(obj: bpy.types.Object) -> bool:
    return FLIGHT_KEY in obj


def flight_of(obj: bpy.types.Object, scene: bpy.types.Scene, last_frame: int) -> Flight:
    """The keyed flight of a piece from its launch to `last_frame` (one row per frame)."""
    return _flight(
        Launch.from_dict(obj[FLIGHT_KEY]), RigidBodyOptions.from_dict(obj[rigid_bodies.BODY_KEY]), scene, last_frame
    )


def _flight(launch: Launch, options: RigidBodyOptions, scene: bpy.types.Scene, last_frame: int) -> Flight:
    flight = free_flight(
        launch.location,
        launch.quaternion,
        launch.velocity,
        launch.angular,
        rigid_bodies.step_times(scene, launch.frame + 1, last_frame),
        gravity=rigid_bodies.gravity(scene),
        linear_damping=options.linear_damping,
        angular_damping=options.angular_damping,
        substeps=rigid_bodies.substeps(scene),
    )
    return flight if launch.floor is None else resting_on_floor(flight, launch.floor + launch.depth)


def floor_under(source: bpy.types.Object, motion: Motion, lowest_z: float) -> float | None:
    """The floor a cut source's pieces fly over: what it stood on, when it stood still.

    Bullet does not see a piece in flight, so the pieces of a prop resting on
    the ground would sink through it while blade mode is on. A piece cut again
    in flight keeps its floor; a moving source has none (see docs/physics.md).
    """
    if is_in_flight(source):
        return Launch.from_dict(source[FLIGHT_KEY]).floor
    return lowest_z if np.linalg.norm(motion.linear) < REST_SPEED else None


def flight_motion(obj: bpy.types.Object, scene: bpy.types.Scene) -> Motion:
    """How a piece on its flight moves at the current frame: exactly, from the flight itself."""
    frame = scene.frame_current
    flight = flight_of(obj, scene, max(frame, Launch.from_dict(obj[FLIGHT_KEY]).frame))
    return Motion(frame, flight.velocities[-1], flight.angular_velocities[-1], flight.locations[-1])


def launch_pieces(
    scene: bpy.types.Scene,
    source: bpy.types.Object,
    pieces: list[Piece],
    normal,
    speed: float,
    motion: Motion,
    options: RigidBodyOptions,
    floor: float | None = None,
) -> None:
    """Send the pieces of `source` on their flights from the current frame, over `floor` if any.

    Each piece (a new object, origin at its centre of mass) keeps the source's
    motion and gets its share of an equal and opposite separation impulse along
    `normal`: the two sides part at `speed`. The source is hidden from this
    frame on.
    """
    frame = scene.frame_current
    normal = np.asarray(normal, dtype=np.float64)
    normal = normal / np.linalg.norm(normal)
    gains = separation_speeds([piece.mass for piece in pieces], [piece.side for piece in pieces], speed)
    last = max(rigid_bodies.cache_range(scene)[1], scene.frame_end, frame)
    for piece, gain in zip(pieces, gains):
        obj = piece.obj
        matrix = np.array(obj.matrix_world, dtype=np.float64)
        obj.rotation_mode = "QUATERNION"
        center = matrix[:3, 3]
        launch = Launch(
            frame,
            center,
            quat_from_matrix(matrix),
            velocity_at(center, motion.origin, motion.linear, motion.angular) + normal * gain,
            np.asarray(motion.angular, dtype=np.float64),
            floor,
            float(piece.depth),
        )
        obj[FLIGHT_KEY] = launch.as_dict()
        obj[rigid_bodies.BODY_KEY] = options.as_dict()
        obj[MASS_KEY] = float(piece.mass)
        _key_flight(obj, _flight(launch, options, scene, last), frame)
        for path in ("hide_viewport", "hide_render"):
            fcurves.key_values(obj, path, [frame - 1, frame], [1.0, 0.0], "CONSTANT")
    _hide_source(source, scene, frame)


def _key_flight(piece: bpy.types.Object, flight: Flight, first: int) -> None:
    """Key the piece's pose along `flight` from frame `first` on, and nothing after it."""
    last = first + len(flight.locations) - 1
    frames = np.arange(first, last + 1)
    quaternions = continuous_quaternions(flight.quaternions)
    for i in range(3):
        fcurves.key_values(piece, "location", frames, flight.locations[:, i], "LINEAR", i, replace_after=True)
    for i in range(4):
        fcurves.key_values(piece, "rotation_quaternion", frames, quaternions[:, i], "LINEAR", i, replace_after=True)


def _hide_source(source: bpy.types.Object, scene: bpy.types.Scene, frame: int) -> None:
    if source.rigid_body is None or is_in_flight(source):
        for path in ("hide_viewport", "hide_render"):
            fcurves.key_switch(source, path, frame, 1.0)
        launch = source.pop(FLIGHT_KEY, None)
        if launch is not None:  # cut again in flight: it never becomes a body, and is seen no more
            flight = _flight(
                Launch.from_dict(launch), RigidBodyOptions.from_dict(source[rigid_bodies.BODY_KEY]), scene, frame
            )
            _key_flight(source, flight, int(launch["frame"]))
        return
    # A body keyed now would disturb the live simulation: hidden now, keyed at the hand-over.
    source[HIDDEN_FROM_KEY] = frame
    source.hide_set(True)


def show_hidden_sources(scene: bpy.types.Scene) -> None:
    """Show the sources waiting for the hand-over before their cut's frame, hide them from it on."""
    frame = scene.frame_current
    for obj in scene.objects:
        if HIDDEN_FROM_KEY in obj:
            hidden = frame >= obj[HIDDEN_FROM_KEY]
            if obj.hide_get() != hidden:
                obj.hide_set(hidden)


def waiting(scene: bpy.types.Scene) -> bool:
    """Whether pieces or sources wait for a hand-over."""
    return any(FLIGHT_KEY in obj or HIDDEN_FROM_KEY in obj for obj in scene.objects)


def release_frame(scene: bpy.types.Scene, frame: int) -> int:
    """The frame a piece handed over at `frame` turns dynamic."""
    start, _ = rigid_bodies.cache_range(scene)
    return frame + KINEMATIC_FRAMES + (1 if frame <= start else 0)  # built on the start frame: one step more


def check_hand_over(scene: bpy.types.Scene) -> None:
    """Raise ValueError naming why pieces could not be handed over now; checked before anything is made."""
    world = scene.rigidbody_world
    if world is None:
        return
    if world.point_cache.is_baked:
        raise ValueError("the rigid body cache is baked: free the bake to cut with physics")
    for body in world.collection.all_objects if world.collection else ():
        groups = body.rigid_body.collision_collections if body.rigid_body else ()
        if groups and groups[GHOST_COLLECTION] and sum(groups) > 1:
            raise ValueError(
                f"'{body.name}' uses collision collection {GHOST_COLLECTION + 1}, which blade_slice keeps "
                "for pieces that are not in play: move it to another collection"
            )


def hand_over(scene: bpy.types.Scene, frame: int | None = None) -> tuple[list[bpy.types.Object], str | None]:
    """Make every waiting piece a rigid body taking over at `frame` (default: now); key the sources out.

    Returns the new bodies, and a note when the rigid body cache had to grow
    to cover the release. The simulation must then be re-run to `frame`
    (`rigid_bodies.Resimulation`) for Bullet to stand where a replay would.
    """
    frame = scene.frame_current if frame is None else frame
    check_hand_over(scene)
    pieces = [obj for obj in scene.objects if FLIGHT_KEY in obj]
    sources = [obj for obj in scene.objects if HIDDEN_FROM_KEY in obj]
    if not pieces and not sources:
        return [], None
    world = rigid_bodies.ensure_rigid_body_world(scene)
    release = release_frame(scene, frame)
    note = None
    if release > world.point_cache.frame_end:
        world.point_cache.frame_end = release
        note = f"the rigid body cache now ends at frame {release}, to cover the pieces' release"
    for source in sources:
        cut = int(source.pop(HIDDEN_FROM_KEY))
        source.hide_set(False)
        fcurves.ensure_own_action(source)
        for path in ("hide_viewport", "hide_render"):
            fcurves.key_switch(source, path, cut, 1.0)
        if source.rigid_body is not None:
            _key_collision_switch(source, frame + 1, to_ghost=True)
            if source.rigid_body.type == "ACTIVE":
                fcurves.key_switch(source, "rigid_body.enabled", frame + 1, 0.0)
    for piece in pieces:
        _take_over(piece, scene, frame, release)
    collision_shapes.place_helpers(scene)
    return pieces, note


def _take_over(piece: bpy.types.Object, scene: bpy.types.Scene, frame: int, release: int) -> None:
    launch = Launch.from_dict(piece.pop(FLIGHT_KEY))
    options = RigidBodyOptions.from_dict(piece[rigid_bodies.BODY_KEY])
    # Keyed on to the release, with the time scales keyed now (slow motion eases back from the hand-over).
    _key_flight(piece, _flight(launch, options, scene, max(release - 1, launch.frame)), launch.frame)
    rigid_bodies.make_fragment_body(scene, piece, float(piece.pop(MASS_KEY)), options, place=False)
    fcurves.key_values(piece, "rigid_body.kinematic", [launch.frame, release - 1, release], [1.0, 1.0, 0.0], "CONSTANT")
    _key_collision_switch(piece, frame + 1, to_ghost=False, own=options.collision_collections)


def _key_collision_switch(obj: bpy.types.Object, frame: int, to_ghost: bool, own=None) -> None:
    """Switch `obj` between its own collision collections and the ghost one at `frame`."""
    own = list(own) if own is not None else rigid_bodies.collections_in_play(obj)
    ghost = [i == GHOST_COLLECTION for i in range(COLLISION_COLLECTION_COUNT)]
    before, after = (own, ghost) if to_ghost else (ghost, own)
    for i in range(COLLISION_COLLECTION_COUNT):
        if before[i] != after[i]:
            fcurves.key_values(
                obj,
                "rigid_body.collision_collections",
                [frame - 1, frame],
                [float(before[i]), float(after[i])],
                "CONSTANT",
                i,
            )


def source_motions(sources, scene: bpy.types.Scene) -> list[Motion]:
    """How each source moves at the current frame, found without re-running the simulation.

    A piece in flight knows its motion exactly; a rigid body's comes from the
    poses recorded as frames were shown; an object that can move otherwise (an
    animation, a parent, constraints) is looked back on; anything else stands still.
    """
    frame = scene.frame_current
    recorded = motion_record.recorded_motions(sources, scene)
    motions: list[Motion | None] = []
    for source, motion in zip(sources, recorded):
        if is_in_flight(source):
            motion = flight_motion(source, scene)
        elif motion is None and not _can_move(source):
            origin = np.array(source.matrix_world.translation, dtype=np.float64)
            motion = Motion(frame, np.zeros(3), np.zeros(3), origin)
        motions.append(motion)
    missing = [k for k, motion in enumerate(motions) if motion is None]
    if missing:
        for k, motion in zip(missing, motion_record.motions_looking_back([sources[k] for k in missing], scene)):
            motions[k] = motion
    return motions


def _can_move(obj: bpy.types.Object) -> bool:
    while obj is not None:
        if obj.rigid_body is not None or obj.animation_data is not None or obj.constraints:
            return True
        obj = obj.parent
    return False


@persistent
def _show_sources_on_frame_change(scene: bpy.types.Scene, *_args) -> None:
    show_hidden_sources(scene)


def register() -> None:
    bpy.app.handlers.frame_change_post.append(_show_sources_on_frame_change)


def unregister() -> None:
    if _show_sources_on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(_show_sources_on_frame_change)
