"""The cut pipeline every tool that cuts runs: slice, blade mode (through slice), shatter and the bake (through it).

    source = prepare(obj, context, options)              # checks, the mesh read as core arrays
    pieces = <the tool's core cut>(source.data, ..., **source.core_options(options))
    ready_for_physics(scene)                             # with physics, before anything is made
    with CutTransaction(obj, options.cap_material) as transaction:
        made = materialize(transaction, source, pieces, options, collections)
        note = give_bodies(scene, source, made, options, Launch(...))   # with physics
    retire(source, made.objects, options, context, launched=...)
    select(context, made.objects)                        # an operator's last step

What a tool adds (a plane or a shatter's cells, marks on the caps, glue) it
does between these steps; nothing changes in the scene before the transaction,
and a failure inside it removes what was made.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import bpy
import numpy as np
from mathutils import Matrix

from ..core import MeshData
from ..core.mesh.convex import hull_halves, solid_volume
from ..core.mesh.mass import extent, is_closed, volumes_and_centers
from ..core.mesh.mesh_data import check_positions
from ..core.mesh.parts import split_parts
from ..core.mesh.transforms import as_matrix, determinant, translation
from ..mesh import mesh_io
from ..physics import collision_shapes, handoff, rigid_bodies
from ..physics.hulls import hull_volume
from ..physics.motion_record import Motion
from ..ui.preferences import get_preferences
from . import fragments
from .cap_material import cap_slot_index, existing_cap_material
from .errors import SliceError, errors_named
from .transaction import CutTransaction

if TYPE_CHECKING:
    from .slicing import SliceOptions

# What a core cut gives for each piece: its mesh, its cap faces, its cap edges.
CorePiece = tuple[MeshData, np.ndarray, np.ndarray]


# -- prepare -------------------------------------------------------------------


@dataclass(frozen=True)
class Source:
    """An object checked and read for cutting: its mesh as core arrays (valid: `read_mesh_to_cut`), where it stands,
    its material slots."""

    obj: bpy.types.Object
    data: MeshData
    info: mesh_io.MeshInfo
    matrix: np.ndarray  # object to world, 4x4
    materials: list[bpy.types.Material | None]
    cap_index: int  # the material slot of the cap faces
    # The registered fields its fragments take over, by struct type (`fragments.RegisteredFields`): a stroke's cuts
    # share them.
    registered: fragments.RegisteredFields = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.obj.name

    def core_options(self, options: SliceOptions) -> dict[str, Any]:
        """The cap keywords every core cut takes (`slice_mesh`, `fracture_steps`)."""
        return {
            "cap": options.cap,
            "cap_material_index": self.cap_index,
            "cap_uv": options.cap_uv,
            "cap_uv_size": options.cap_uv_size,
            "uv_matrix": self.matrix,
            "cap_uv_maps": projected_uv_maps(self.obj, self.data, options.cap_uv_maps),
        }


@dataclass(frozen=True)
class Stroke:
    """What the cuts of one stroke (several objects cut at one frame, `ui.operators.cut_objects`) share, found once
    before the first: the context's depsgraph, evaluated (the cuts move no other object, and each cut would evaluate
    the last one's new objects), and the collections marked uncuttable (`fragments.protected_collections`); and,
    as the cuts find them, the registered fields of each struct type (nothing registers properties meanwhile)."""

    depsgraph: bpy.types.Depsgraph
    protected: dict[bpy.types.Collection, bpy.types.Collection]
    registered: fragments.RegisteredFields = field(default_factory=dict)

    @classmethod
    def begin(cls, context: bpy.types.Context) -> Stroke:
        return cls(context.evaluated_depsgraph_get(), fragments.protected_collections())


def prepare(
    obj: bpy.types.Object | None,
    context: bpy.types.Context,
    options: SliceOptions,
    stroke: Stroke | None = None,
) -> Source:
    """Check that `obj` can be cut and read it; SliceError naming why not. Changes nothing in the scene.

    Without a `stroke` the depsgraph is evaluated now, so that a script that has just moved `obj` cuts it where it
    stands."""
    obj = check_sliceable(obj, stroke.protected if stroke is not None else None)
    if obj.mode == "EDIT":
        obj.update_from_editmode()
    depsgraph = stroke.depsgraph if stroke is not None else context.evaluated_depsgraph_get()
    data, info = read_mesh_to_cut(obj, depsgraph, options.use_evaluated)
    materials = [slot.material for slot in obj.material_slots]
    # The shared material is made only once pieces are, so a miss or a cancel leaves no trace.
    cap_index = cap_slot_index(materials, cap_material_of(options) or existing_cap_material())
    matrix = as_matrix(np.array(obj.matrix_world))
    return Source(obj, data, info, matrix, materials, cap_index, stroke.registered if stroke is not None else {})


def scene_of(context: bpy.types.Context) -> bpy.types.Scene:
    """The scene to cut in; SliceError for a context without one."""
    if context.scene is None:
        raise SliceError("there is no scene in this context to cut in")
    return context.scene


def check_sliceable(
    obj: bpy.types.Object | None, protected: dict[bpy.types.Collection, bpy.types.Collection] | None = None
) -> bpy.types.Object:
    """`obj`, if it can be cut; else SliceError naming why not (`protected`: as `fragments.uncuttable_reason`)."""
    if obj is None:
        raise SliceError("no object given")
    if obj.type not in mesh_io.MESH_LIKE_TYPES:
        raise SliceError(f"{obj.name} is {mesh_io.type_phrase(obj)}, which has no mesh to cut")
    if obj.library is not None:
        raise SliceError(f"{obj.name} is linked from a library and cannot be changed")
    reason = fragments.uncuttable_reason(obj, protected)
    if reason:
        raise SliceError(reason)
    return obj


def read_mesh_to_cut(
    obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph, evaluated: bool
) -> tuple[MeshData, mesh_io.MeshInfo]:
    """`mesh_io.read_mesh`, with a mesh the core refuses (a face that uses a vertex twice, two edges between the
    same vertices: what Blender's own validate would change; a position not finite) reported as a SliceError naming
    the object. What it gives passed every check of `MeshData.validate`, so a cut need not check it again."""
    with errors_named(obj.name, " (Mesh.validate() repairs it)"):
        data, info = mesh_io.read_mesh(obj, depsgraph, evaluated=evaluated)
    with errors_named(obj.name):
        check_positions(data.positions)  # the one check of `validate` that building the MeshData leaves out
    return data, info


def cap_material_of(options: SliceOptions) -> bpy.types.Material | None:
    """The cap material the options chose (`SliceOptions` turns a name into the material)."""
    material = options.cap_material
    assert not isinstance(material, str)  # SliceOptions.__post_init__ looked it up
    return material


def with_shared_cap_material(options: SliceOptions) -> SliceOptions:
    """`options`, with the shared cap material in it when they chose that one and it exists: the cuts of a stroke
    then do not each look for it among every material."""
    if options.cap_material is not None:
        return options
    material = existing_cap_material()
    return options if material is None else replace(options, cap_material=material)


def projected_uv_maps(obj: bpy.types.Object, data: MeshData, choice: str | Sequence[str]) -> list[str] | None:
    """The UV maps of `data` that get the cap projection, for `SliceOptions.cap_uv_maps` (None: all)."""
    if choice == "ALL":
        return None
    if choice != "RENDER":
        return [choice] if isinstance(choice, str) else list(choice)
    uv_maps = [name for name, attribute in data.attributes.items() if attribute.is_uv_map]
    layers = mesh_io.mesh_of(obj).uv_layers if obj.type == "MESH" else None
    render = next((layer.name for layer in layers if layer.active_render), None) if layers else None
    return [render] if render in uv_maps else uv_maps[:1]


def ready_for_physics(scene: bpy.types.Scene) -> None:
    """Check that pieces can join the simulation now and make Bullet stand at this frame; SliceError if not."""
    try:
        handoff.check_world(scene)
        handoff.make_live(scene)
    except ValueError as error:
        raise SliceError(str(error)) from None


# -- materialize ---------------------------------------------------------------


@dataclass
class Made:
    """The objects made from a core cut's pieces, with their world-space volumes.

    A core piece becomes one object per connected part (`SliceOptions.separate_parts`), or none when it
    is a sliver: `part_counts` holds how many each became, in order.
    """

    objects: list[bpy.types.Object]
    own_volumes: list[float]  # each part's own volume (`build_fragments`), in the mesh's units
    parts: list[CorePiece]  # each object's mesh, cap faces and cap edges, as written (in the object's own space)
    centers: list[np.ndarray]  # where each object's origin is in the source's mesh (its part moved by minus it)
    scale: float  # how the source's matrix scales volumes
    part_counts: list[int] = field(default_factory=list)

    @functools.cached_property
    def closed(self) -> list[bool]:
        """Whether each part encloses a volume (`is_closed`): what a body weighs by and collides as depend on it."""
        return [is_closed(mesh) for mesh, _, _ in self.parts]

    @functools.cached_property
    def volumes(self) -> list[float]:
        """What a body of each part weighs by, in world space (`solid_volume`): only bodies need it, and an open
        part's hull costs as much as its recentring."""
        return [
            solid_volume(mesh, hull_volume, own_volume=own, closed=closed) * self.scale
            for (mesh, _, _), own, closed in zip(self.parts, self.own_volumes, self.closed)
        ]

    @property
    def dropped(self) -> int:
        """Core pieces left out as slivers (`SliceOptions.sliver_size`)."""
        return sum(count == 0 for count in self.part_counts)

    def pairs(self) -> list[tuple[bpy.types.Object, float]]:
        return list(zip(self.objects, self.volumes))


def materialize(
    transaction: CutTransaction,
    source: Source,
    pieces: Sequence[CorePiece],
    options: SliceOptions,
    collections: list[bpy.types.Collection],
    *,
    all_slivers: str = "every piece is",
) -> Made:
    """A new object per part of each core piece, in `collections`, kept by `transaction`.

    SliceError when every piece is a sliver (`all_slivers` names them in the message).
    """
    sliver_size = local_size(options.sliver_size, source.matrix)
    per_piece = [split_into_parts(piece, options.separate_parts, sliver_size) for piece in pieces]
    parts = [part for piece_parts in per_piece for part in piece_parts]
    if not parts:
        raise SliceError(f"{source.name}: {all_slivers} smaller than the sliver size {options.sliver_size:g} m")
    materials = fragments.fragment_materials(source.materials, transaction.cap_material(), source.cap_index)
    info = replace(source.info, materials=tuple(materials))
    built = build_fragments(
        source.obj,
        parts,
        info,
        source.matrix,
        collections=collections,
        parented=not options.physics,
        registered=source.registered,
    )
    objects = transaction.keep([obj for obj, _, _, _ in built])
    scale = abs(determinant(source.matrix[:3, :3]))
    return Made(
        objects,
        [volume for _, volume, _, _ in built],
        [part for _, _, _, part in built],
        [center for _, _, center, _ in built],
        scale,
        [len(p) for p in per_piece],
    )


def fragment_collections(source: bpy.types.Object, scene: bpy.types.Scene) -> list[bpy.types.Collection]:
    """The source's collections but the rigid body world's, which a piece joins when it becomes a body."""
    world = scene.rigidbody_world
    physics_collections = {world.collection, world.constraints} if world is not None else set()
    return [c for c in fragments.users_collection(source) if c not in physics_collections] or [scene.collection]


def split_into_parts(half: CorePiece, separate: bool, sliver_size: float = 0.0) -> list[CorePiece]:
    """(mesh, cap faces, cap edges) of each connected part of a half, or of the whole half; none for a sliver.

    A part whose bounding box's diagonal is below `sliver_size` (in the mesh's
    units) joins the nearest part of the half (`split_parts`); a half that is all
    sliver gives nothing. Parts that overlap (a shell inside a shell) stay one
    piece: as rigid bodies they would start inside one another.
    """
    if separate:
        pieces = split_parts(*half, min_size=sliver_size, join_overlapping=True)
        parts = [(part.mesh, part.cap_faces, part.cap_edges) for part in pieces]
    else:
        parts = [half]
    return [part for part in parts if not _is_sliver(part[0], sliver_size)]


def local_size(size: float, matrix: np.ndarray) -> float:
    """A world-space length in the units of the mesh that `matrix` places, by its mean scale."""
    return size / abs(determinant(matrix[:3, :3])) ** (1.0 / 3.0)


def _is_sliver(mesh: MeshData, sliver_size: float) -> bool:
    return mesh.num_faces == 0 or math.hypot(*extent(mesh.positions).tolist()) < sliver_size


def build_fragments(
    source: bpy.types.Object,
    parts: Sequence[CorePiece],
    info: mesh_io.MeshInfo,
    matrix: np.ndarray,
    *,
    collections: list[bpy.types.Collection] | None = None,
    parented: bool,
    registered: fragments.RegisteredFields | None = None,
) -> list[tuple[bpy.types.Object, float, np.ndarray, CorePiece]]:
    """One new object per (MeshData, cap faces, cap edges) part, with its origin at its centre of mass.

    Returns (object, volume, origin, part as written): the volume the part's faces enclose
    (`mass.volumes_and_centers`, unsigned) in the mesh's units, an open part's that of its faces closed by cones
    to a point (`Made.volumes` gives what a body weighs by), and where the object's origin is in the mesh. All or
    nothing: if one part fails, the objects made before it are removed again. `registered`: as
    `fragments.FragmentMaker` takes it.
    """
    made: list[tuple[bpy.types.Object, float, np.ndarray, CorePiece]] = []
    maker = fragments.FragmentMaker(source, parented, collections, info, registered)
    name = fragments.fragment_name(source)
    # The parts' volumes and centres in one pass: a small part's costs are mostly per numpy call.
    measured = volumes_and_centers([data for data, _, _ in parts])
    try:
        for (data, cap_faces, cap_edges), (volume, center) in zip(parts, measured):
            if maker.modifiers:  # the kept modifiers work about the source's origin
                centered, center = data, np.zeros(3)
            else:
                centered, center = _recentered(data, center)
            mesh = mesh_io.write_mesh(centered, name, info, cap_faces, cap_edges, checked=True)
            fragment = maker.make(mesh, centered, Matrix((matrix @ translation(center)).tolist()))
            made.append((fragment, abs(volume), center, (centered, cap_faces, cap_edges)))
    except Exception:
        for fragment, *_ in made:
            fragments.remove_object(fragment)
        raise
    return made


def _recentered(half: MeshData, center: np.ndarray) -> tuple[MeshData, np.ndarray]:
    """The half moved so its centre of mass `center` is at the origin (Blender spins a body about its origin)."""
    offset = center.astype(half.positions.dtype)  # moved in the positions' own type: one pass, no float64 copy
    return half.moved(half.positions - offset), offset.astype(np.float64)


# -- launch --------------------------------------------------------------------


@dataclass(frozen=True)
class Launch:
    """How pieces leave at the cut: with the source's motion, the sides parting at `speed` along `normal`."""

    motion: Motion
    normal: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 1.0)
    speed: float = 0.0  # m/s
    sides: Sequence[float] | None = None  # +1 or -1 per object (None: all +1)


def give_bodies(
    scene: bpy.types.Scene,
    source: Source,
    made: Made,
    options: SliceOptions,
    launch: Launch | None,
    hulls: Sequence[MeshData | None] | None = None,
) -> str | None:
    """Make the pieces rigid bodies; returns a note for the user, if any (`handoff.launch_pieces`).

    With a launch they are in the simulation from this frame on; without one they rest deactivated until
    something hits them (a kinematic hand-off would wake them). `hulls`: each object's share of the source's
    collision hull, if any (`inherited_hulls`).
    """
    body_options, masses = piece_bodies(source.obj, made.pairs(), options)
    known = [
        collision_shapes.KnownShape(mesh, volume, closed, hull)
        for (mesh, _, _), volume, closed, hull in zip(
            made.parts, made.own_volumes, made.closed, hulls or [None] * len(made.objects)
        )
    ]
    if launch is None:
        for fragment, mass, shape in zip(made.objects, masses, known):
            rigid_bodies.make_fragment_body(
                scene, fragment, mass, body_options, start_deactivated=True, place=False, known=shape
            )
        collision_shapes.place_helpers(scene)
        return None
    sides = launch.sides if launch.sides is not None else [1.0] * len(made.objects)
    pieces = [handoff.Piece(*piece) for piece in zip(made.objects, sides, masses, known)]
    return handoff.launch_pieces(scene, source.obj, pieces, launch.normal, launch.speed, launch.motion, body_options)


def inherited_hulls(
    source: Source, made: Made, plane_point: np.ndarray, plane_normal: np.ndarray
) -> list[MeshData | None]:
    """Each object's share of the source's collision hull (`collision_shapes.hull_of`), moved into its own space,
    for a cut of the source by the plane (in its mesh's space) whose halves became `made`, the upper half's first.

    A convex source's halves are convex, each inside its side of the source's hull, so its pieces need not build
    hulls of their own. None for each object of a half that fell into several, and for all when the source has no
    hull of its own or no closed piece needs a helper (the rest collide as Blender's own hull of their mesh)."""
    parts = zip(made.parts, made.closed)
    if not any(closed and collision_shapes.needs_helper(mesh.num_vertices, True) for (mesh, _, _), closed in parts):
        return [None] * len(made.objects)
    hull = collision_shapes.hull_of(source.obj)
    halves = hull_halves(hull, plane_point, plane_normal) if hull is not None else None
    if halves is None:
        return [None] * len(made.objects)
    shares: list[MeshData | None] = []
    for half, count in zip(halves, made.part_counts):
        shares += [half] if count == 1 else [None] * count
    return [
        None if share is None else share.moved(share.positions - center) for share, center in zip(shares, made.centers)
    ]


def piece_bodies(
    source: bpy.types.Object, made: Sequence[tuple[bpy.types.Object, float]], options: SliceOptions
) -> tuple[rigid_bodies.RigidBodyOptions, list[float]]:
    """The rigid body options and masses for new (fragment, volume) pairs.

    A source with a mass (an active body: every piece of an earlier cut is one) shares it out by
    the pieces' volumes, so they weigh what it weighed, cut after cut; without
    one (or with `options.density` given) a piece weighs density x its volume.
    Pieces without volume (of a sheet) weigh Blender's least mass, 1 g.
    """
    volumes = [volume for _, volume in made]
    total = sum(volumes)
    mass = _source_mass(source) if options.density is None else None
    density = options.density
    if mass is not None:
        density = mass / total if total > 0.0 else get_preferences().density
    body_options = rigid_bodies.body_options_for(source, density, options.collision_shape)
    return body_options, [max(body_options.density * volume, rigid_bodies.MIN_MASS) for volume in volumes]


def _source_mass(source: bpy.types.Object) -> float | None:
    """What `source` weighs: its active body's mass, if it has one."""
    body = source.rigid_body
    return float(body.mass) if body is not None and body.type == "ACTIVE" else None


# -- retire and select ---------------------------------------------------------


def retire(
    source: Source,
    pieces: list[bpy.types.Object],
    options: SliceOptions,
    context: bpy.types.Context,
    launched: bool,
    update_view_layer: bool = True,
) -> None:
    """The source once its pieces exist: its children go to them; launched, it stays, keyed hidden from this
    frame on (`handoff`), so that a replay shows it whole before; else it is removed, or hidden when kept.
    Without `update_view_layer` the caller updates the view layer after removing it (`fragments.remove_object`)."""
    fragments.adopt_children(source.obj, pieces)
    if not launched:
        fragments.retire_source(source.obj, options.keep_source, context, update_view_layer)


def select(context: bpy.types.Context, objects: Sequence[bpy.types.Object]) -> None:
    """Make the new pieces the selection, the first one active: what an artist works on next."""
    view_layer = context.view_layer
    if view_layer is None or not objects:
        return
    for obj in list(view_layer.objects.selected):  # not every object: 2 ms a cut in a file of 2,000
        if obj is not None:  # an object removed since the view layer's last update
            obj.select_set(False)
    for obj in objects:
        obj.select_set(True)
    view_layer.objects.active = objects[0]
