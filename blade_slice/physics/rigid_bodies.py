"""The rigid body world and the bodies of cut pieces: what each piece gets, and re-running the simulation."""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import bpy
import numpy as np

from ..core.mesh.convex import solid_volume
from ..mesh import mesh_io
from ..ui.preferences import DEFAULT_DENSITY, get_preferences
from . import collision_shapes, fcurves
from .collision_shapes import ORPHAN_COLLECTION as GHOST_COLLECTION
from .hulls import hull_volume

log = logging.getLogger(__name__)

COLLISION_COLLECTION_COUNT = 20
COLLISION_SHAPES = collision_shapes.SHAPES
MIN_MASS = 0.001  # Blender's own lower limit for rigid body mass
TIME_SCALE_PATH = "rigidbody_world.time_scale"
SUBSTEPS = 30  # per frame, in a world blade_slice makes
# A piece that is not a rigid body yet keeps the options of its body-to-be here.
BODY_KEY = "blade_slice_body"


@dataclass(frozen=True)
class RigidBodyOptions:
    """What a piece's rigid body gets; its mass is `density` x its volume."""

    collision_shape: str = "AUTO"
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

    def as_dict(self) -> dict[str, Any]:
        """A form that an ID property can hold."""
        values = asdict(self)
        values["collision_collections"] = [int(flag) for flag in self.collision_collections]
        return values

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> RigidBodyOptions:
        values = dict(values)
        values["collision_collections"] = tuple(bool(flag) for flag in values["collision_collections"])
        return cls(**values)


def body_options_for(
    source: bpy.types.Object,
    density: float | None = None,
    collision_shape: str = "AUTO",
    source_volume: float | None = None,
) -> RigidBodyOptions:
    """What a piece of `source` gets: friction, bounciness, damping... of the source's body if any.

    Density is `density` if given; else, for an active rigid body source, its
    mass over its volume (`source_volume` in m^3, read from its mesh when
    None), so the pieces together weigh what it weighed; else (no body, or a
    passive one, whose mass Blender ignores) the add-on's preference. A piece
    cut again passes on what it was given.
    """
    inherited = source.get(BODY_KEY)
    if inherited is not None:
        options = RigidBodyOptions.from_dict(inherited)
        return dataclasses.replace(
            options, collision_shape=collision_shape, density=options.density if density is None else density
        )
    body = source.rigid_body
    if density is None:
        if body is not None and body.type == "ACTIVE":
            density = body.mass / _source_volume(source, source_volume)
        else:
            density = get_preferences().density
    if body is None:
        return RigidBodyOptions(collision_shape=collision_shape, density=density)
    return RigidBodyOptions(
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

    Its own, or for a piece that is still a ghost the ones keyed for when it takes over.
    """
    if obj.rigid_body is None:
        raise ValueError(f"'{obj.name}' is no rigid body: it collides in no collections")
    current = list(obj.rigid_body.collision_collections)
    current[GHOST_COLLECTION] = False
    if any(current):
        return current
    keyed = [False] * COLLISION_COLLECTION_COUNT
    for i in range(COLLISION_COLLECTION_COUNT):
        curve = fcurves.find_fcurve(obj, "rigid_body.collision_collections", i)
        if curve is not None and len(curve.keyframe_points):
            keyed[i] = curve.keyframe_points[-1].co[1] > 0.5
    keyed[GHOST_COLLECTION] = False
    return keyed if any(keyed) else [i == 0 for i in range(COLLISION_COLLECTION_COUNT)]


def _source_volume(source: bpy.types.Object, given: float | None) -> float:
    if given is None:
        data, _ = mesh_io.read_mesh(source)
        scale = abs(float(np.linalg.det(np.array(source.matrix_world.to_3x3()))))
        given = solid_volume(data, hull_volume) * scale  # an open mesh weighs as its hull
    if not (math.isfinite(given) and given > 0.0):
        raise ValueError(f"the volume of '{source.name}' must be positive to give its density, got {given!r}")
    return given


def ensure_rigid_body_world(scene: bpy.types.Scene) -> bpy.types.RigidBodyWorld:
    """The scene's rigid body world, made if missing, with a collection for its bodies."""
    world = scene.rigidbody_world
    if world is None:
        with bpy.context.temp_override(scene=scene):
            bpy.ops.rigidbody.world_add()
        world = scene.rigidbody_world
        assert world is not None, "world_add() made no world"
        # Pieces whose hulls overlap (the open shell of a face and the eyes in it) are pushed apart
        # without the energy that would throw them away (docs/physics.md).
        world.use_split_impulse = True
        # Pieces collide without a margin (collision_shapes): at Blender's 10 substeps a piece landing on a
        # piece sank up to 68 mm before Bullet caught it, at 30 at most 10 (docs/physics.md).
        world.substeps_per_frame = SUBSTEPS
    if world.collection is None:  # world_add() leaves it empty
        world.collection = bpy.data.collections.new("RigidBodyWorld")
    return world


def make_fragment_body(
    scene: bpy.types.Scene,
    fragment: bpy.types.Object,
    mass: float,
    options: RigidBodyOptions,
    *,
    start_deactivated: bool = False,
    place: bool = True,
    known: collision_shapes.KnownShape | None = None,
) -> bpy.types.RigidBodyObject:
    """Make `fragment` (a mesh whose origin is its centre of mass) an active body of the scene's world.

    Its collision shape is `options.collision_shape` as `collision_shapes.setup_collision` makes it:
    a reduced hull, or convex parts for a concave piece. `known` is what the cut that made the fragment knows
    of it: its mesh is then not read back from Blender, nor its volume measured again.
    Making many bodies, pass `place=False` and call `collision_shapes.place_helpers(scene)` once after the last.
    """
    if fragment.type != "MESH":
        raise ValueError(f"only meshes can be rigid bodies, '{fragment.name}' is not a mesh")
    if not (math.isfinite(mass) and mass > 0.0):
        raise ValueError(f"the mass of '{fragment.name}' must be positive, got {mass!r}")
    bodies = ensure_rigid_body_world(scene).collection
    assert bodies is not None, "the world was given a collection"
    if fragment.name not in bodies.objects:
        bodies.objects.link(fragment)  # this alone gives it a rigid body
    body = fragment.rigid_body
    assert body is not None, "linking to the world's collection makes a rigid body"
    body.type = "ACTIVE"
    body.enabled = True
    body.kinematic = False
    body.mass = max(mass, MIN_MASS)
    body.friction = options.friction
    body.restitution = options.restitution
    body.linear_damping = options.linear_damping
    body.angular_damping = options.angular_damping
    body.use_margin = options.use_margin
    body.collision_margin = options.collision_margin
    body.collision_collections = options.collision_collections
    body.use_deactivation = start_deactivated  # starting asleep needs deactivation on
    body.use_start_deactivated = start_deactivated
    try:
        collision_shapes.setup_collision(
            scene,
            fragment,
            mesh_io.read_fragment_geometry(fragment) if known is None else known.geometry,
            options.collision_shape,
            place=place,
            volume=None if known is None else known.volume,
            closed=None if known is None else known.closed,
            inherited=None if known is None else known.hull,
        )
    except RuntimeError as error:  # a hull that would not close: Blender's own hull of every vertex is safe
        log.warning("%s collides as Blender's convex hull: %s", fragment.name, error)
        collision_shapes.remove_collision_helpers(fragment)
        body.collision_shape = "CONVEX_HULL"
    return body


def frame_time(scene: bpy.types.Scene) -> float:
    """Seconds per frame at the scene's frame rate."""
    return scene.render.fps_base / scene.render.fps


def time_scale_at(scene: bpy.types.Scene, frame: int) -> float:
    """The rigid body world's time scale during the step that ends at `frame` (keys honoured)."""
    world = scene.rigidbody_world
    if world is None:
        return 1.0
    curve = fcurves.find_fcurve(scene, TIME_SCALE_PATH)
    return curve.evaluate(frame) if curve is not None else world.time_scale


def step_times(scene: bpy.types.Scene, first: int, last: int) -> np.ndarray:
    """Seconds of simulation time in the steps that end at frames first..last."""
    world = scene.rigidbody_world
    curve = fcurves.find_fcurve(scene, TIME_SCALE_PATH) if world is not None else None
    frames = range(first, last + 1)
    scales = (
        [curve.evaluate(f) for f in frames]
        if curve is not None
        else [1.0 if world is None else world.time_scale] * len(frames)
    )
    return frame_time(scene) * np.array(scales, dtype=np.float64)


def gravity(scene: bpy.types.Scene) -> np.ndarray:
    """Acceleration of gravity on the world's bodies, as Blender's rigid body world computes it."""
    world = scene.rigidbody_world
    if not scene.use_gravity or world is None:
        return np.zeros(3)
    weights = world.effector_weights
    assert weights is not None, "every world has effector weights"
    return np.array(scene.gravity, dtype=np.float64) * (weights.gravity * weights.all)


def simulate_to(scene: bpy.types.Scene, frame: int) -> None:
    """Re-run the simulation from the cache's first frame to `frame`, a frame at a time.

    Bullet's state is not in the point cache (poses only), so after the world
    changed before `frame`, or a scrub left Bullet elsewhere, the only way to
    have Bullet stand at `frame` is to step there from the start.
    """
    world = scene.rigidbody_world
    if world is None:
        return
    if world.point_cache.is_baked:
        raise ValueError("the rigid body cache is baked: free the bake to cut with physics")
    start = world.point_cache.frame_start
    # Any change to the world marks the cache outdated; the step to start+1
    # then frees every cached frame and rebuilds Bullet's world from scratch.
    world.time_scale = world.time_scale
    for f in range(start, max(frame, start) + 1):
        scene.frame_set(f)
