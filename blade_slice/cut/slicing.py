"""Cut one Blender object by a world-space plane into two new objects.

This is the pipeline behind the operator, blade mode and shatter:
Blender mesh -> core arrays -> core halves -> two Blender objects. It is also
the function pipelines call:

    >>> from blade_slice import slice_object
    >>> pieces = slice_object(obj, plane_co=(0, 0, 0), plane_no=(0, 0, 1))
    >>> upper, lower = pieces  # or None when the plane misses

Nothing changes in the scene until both halves exist; if anything fails on the
way, what was made is removed again and the source is left as it was.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import bpy
import numpy as np
from mathutils import Matrix

from ..core import MeshData, slice_mesh
from ..core.mesh.convex import solid_volume
from ..core.mesh.mass import volume_and_center
from ..core.mesh.parts import split_parts
from ..core.mesh.transforms import plane_to_local, translation
from ..mesh import mesh_io
from ..physics import handoff, rigid_bodies
from ..physics.hulls import hull_volume
from ..physics.motion_record import Motion
from ..ui.preferences import DEFAULT_SEPARATION_SPEED, get_preferences
from . import events, fragments
from .cap_material import cap_slot_index, default_cap_material, existing_cap_material
from .errors import SliceError, errors_named, named_error

# m: a piece whose bounding box's diagonal is shorter is a sliver. Smaller bodies jitter and tunnel in Bullet,
# whose collision margin is 4 cm by default.
DEFAULT_SLIVER_SIZE = 0.02


@dataclass(frozen=True)
class SliceOptions:
    """How a cut is made; the operators' properties map onto these one to one."""

    cap: bool = True
    cap_material: bpy.types.Material | str | None = None  # a material or its name; None: the shared "Blade Cap"
    cap_uv: str = "BOUNDS"
    cap_uv_size: float = 1.0
    use_evaluated: bool = True
    keep_source: bool = False
    physics: bool = True
    separation_speed: float = DEFAULT_SEPARATION_SPEED  # m/s, the sides' relative speed along the normal
    collision_shape: str = "AUTO"
    density: float | None = None  # kg/m^3; None: from the source's rigid body, else the preference
    separate_parts: bool = True  # each connected part of a half becomes a piece of its own
    # m, world space: a piece whose bounding box's diagonal is shorter joins the nearest piece of its half, or,
    # when the whole half is that small, is dropped (`Pieces.dropped`). It is never a piece of its own.
    sliver_size: float = DEFAULT_SLIVER_SIZE
    # The UV maps that get the cap projection: "RENDER" (the map textures use), "ALL", or names. In the
    # others each cap face is collapsed onto a point, so a lightmap keeps no overlap.
    cap_uv_maps: str | tuple[str, ...] = "RENDER"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.sliver_size) and self.sliver_size >= 0.0):
            raise SliceError(f"sliver_size must be a non-negative number of metres, got {self.sliver_size!r}")
        material = self.cap_material
        if isinstance(material, str):
            material = bpy.data.materials.get(material)
            if material is None:
                raise SliceError(f"there is no material named {self.cap_material!r} for the caps")
            object.__setattr__(self, "cap_material", material)
        elif material is not None and not isinstance(material, bpy.types.Material):
            raise SliceError(f"cap_material must be a material or a material's name, got {material!r}")


def slice_object(obj: bpy.types.Object, plane_co, plane_no, *, context=None, **options):
    """Cut `obj` by the world plane through `plane_co` with normal `plane_no`.

    Returns the new objects as `Pieces`: `(upper, lower)` for the usual two
    (`upper` on the side the normal points to), one per connected part when a
    half falls apart; None when the plane misses the object. Raises
    SliceError when the object cannot be cut. Keyword options are the fields of
    `SliceOptions`. With physics the pieces are rigid bodies in the simulation
    from this frame on (see `handoff`); `pieces.note` says when they turn
    dynamic only after the scene's end.
    """
    context = context or bpy.context
    options = SliceOptions(**options)
    return cut_object(obj, plane_co, plane_no, options, context=context)


def ready_for_physics(scene: bpy.types.Scene) -> None:
    """Check that pieces can join the simulation now and make Bullet stand at this frame; SliceError if not."""
    try:
        handoff.check_world(scene)
        handoff.make_live(scene)
    except ValueError as error:
        raise SliceError(str(error)) from None


def read_mesh_to_cut(obj, depsgraph, evaluated: bool) -> tuple[MeshData, mesh_io.MeshInfo]:
    """`mesh_io.read_mesh`, with a mesh the core refuses (a face that uses a vertex twice, two edges between the
    same vertices: what Blender's own validate would change) reported as a SliceError naming the object."""
    with errors_named(obj.name, " (Mesh.validate() repairs it)"):
        return mesh_io.read_mesh(obj, depsgraph, evaluated=evaluated)


def cut_object(obj, plane_co, plane_no, options: SliceOptions, *, context=None, motion: Motion | None = None):
    """`slice_object` with its options as a `SliceOptions`.

    For cutting several objects at one frame (a blade stroke): `motion` is the
    source's motion found beforehand (`handoff.source_motions`, after
    `ready_for_physics`).
    """
    context = context or bpy.context
    check_sliceable(obj)
    plane_co = np.asarray(plane_co, dtype=np.float64)
    plane_no = np.asarray(plane_no, dtype=np.float64)
    if not (np.isfinite(plane_co).all() and np.isfinite(plane_no).all()) or np.linalg.norm(plane_no) < 1e-12:
        raise SliceError(f"the cutting plane is invalid (point {plane_co.tolist()}, normal {plane_no.tolist()})")
    plane_no = plane_no / np.linalg.norm(plane_no)

    scene = context.scene
    source_name = obj.name
    if obj.mode == "EDIT":
        obj.update_from_editmode()
    data, info = read_mesh_to_cut(obj, context.evaluated_depsgraph_get(), options.use_evaluated)
    matrix = np.array(obj.matrix_world, dtype=np.float64)
    with errors_named(obj.name):
        local_co, local_no = plane_to_local(matrix, plane_co, plane_no)

    # The shared material is made only once a cut happens, so a miss leaves no trace.
    source_materials = [slot.material for slot in obj.material_slots]
    cap_index = cap_slot_index(source_materials, options.cap_material or existing_cap_material())
    with errors_named(obj.name):
        result = slice_mesh(
            data,
            local_co,
            local_no,
            cap=options.cap,
            cap_material_index=cap_index,
            cap_uv=options.cap_uv,
            cap_uv_size=options.cap_uv_size,
            uv_matrix=matrix,
            cap_uv_maps=projected_uv_maps(obj, data, options.cap_uv_maps),
        )
    if result.missed:
        return None

    if options.physics:
        with errors_named(obj.name):
            ready_for_physics(scene)
        if motion is None:
            motion = handoff.source_motions([obj], scene)[0]
    sides = [
        (1.0, result.upper, result.upper_cap_faces, result.upper_cap_edges),
        (-1.0, result.lower, result.lower_cap_faces, result.lower_cap_edges),
    ]
    sliver_size = local_size(options.sliver_size, matrix)
    halves = [(side, split_into_parts(half, options.separate_parts, sliver_size)) for side, *half in sides]
    parts = [(side, *part) for side, half_parts in halves for part in half_parts]
    if not parts:
        raise SliceError(f"{obj.name}: both halves are smaller than the sliver size {options.sliver_size:g} m")
    note = None
    with CutTransaction(obj, options.cap_material) as transaction:
        info = replace(
            info, materials=tuple(fragments.fragment_materials(source_materials, transaction.cap_material(), cap_index))
        )
        made = transaction.keep(
            build_fragments(
                obj,
                [part[1:] for part in parts],
                info,
                matrix,
                parented=not options.physics,
                collections=fragment_collections(obj, scene),
            )
        )
        if options.physics:
            body_options, masses = piece_bodies(obj, made, options)
            piece_sides = [side for side, *_ in parts]
            pieces = [
                handoff.Piece(fragment, side, mass) for (fragment, _), side, mass in zip(made, piece_sides, masses)
            ]
            note = handoff.launch_pieces(scene, obj, pieces, plane_no, options.separation_speed, motion, body_options)

    dropped = sum(not half_parts for _, half_parts in halves)
    pieces = Pieces([fragment for fragment, _ in made], [side for side, *_ in parts], result.open_chains, dropped, note)
    fragments.adopt_children(obj, list(pieces))
    if not options.physics:
        # With physics the source is keyed hidden from this frame on (`handoff`): a replay shows it whole before.
        fragments.retire_source(obj, options.keep_source, context)
    events.notify_slice(source_name, pieces.upper, pieces.lower, plane_co.tolist(), plane_no.tolist())
    return pieces


class CutTransaction:
    """A cut's changes to the scene, all or nothing: slice, blade mode and shatter make pieces inside one.

        with CutTransaction(source, options.cap_material) as cut:
            material = cut.cap_material()  # the shared "Blade Cap" material, made on first use
            made = cut.keep(build_fragments(...))

    If anything fails inside, the objects it keeps are removed, so is a cap
    material it made that nothing uses, and any callbacks given to
    `on_failure` run; a ValueError comes out as a SliceError naming the source.
    """

    def __init__(self, source: bpy.types.Object, cap_material: bpy.types.Material | None):
        self.source_name = source.name
        self._given_material = cap_material
        self._new_material: bpy.types.Material | None = None
        self._kept: list[bpy.types.Object] = []
        self._undo: list = []

    def cap_material(self) -> bpy.types.Material:
        if self._given_material is not None:
            return self._given_material
        material = existing_cap_material()
        if material is None:
            material = self._new_material = default_cap_material()
        return material

    def keep(self, made: list) -> list:
        """Objects (or (object, volume) pairs) to remove if the cut fails; returns `made`."""
        self._kept.extend(item[0] if isinstance(item, tuple) else item for item in made)
        return made

    def on_failure(self, callback) -> None:
        self._undo.append(callback)

    def __enter__(self) -> CutTransaction:
        return self

    def __exit__(self, kind, error, traceback) -> bool:
        if error is None:
            return False
        for obj in self._kept:
            fragments.remove_object(obj)
        for callback in reversed(self._undo):
            callback()
        if self._new_material is not None and self._new_material.users == 0:
            bpy.data.materials.remove(self._new_material)
        if isinstance(error, ValueError) and not isinstance(error, SliceError):
            raise named_error(self.source_name, error) from None
        return False


class Pieces(tuple):
    """The new objects of one cut, those on the normal's side first; `upper` and `lower` give each side's.

    A half that falls apart (a U cut across both arms) gives a piece per part,
    so a cut gives two pieces or more: `upper, lower = pieces` holds for the
    usual two.
    """

    def __new__(cls, objects, sides, open_outlines: int = 0, dropped: int = 0, note: str | None = None):
        pieces = super().__new__(cls, objects)
        pieces.note = note  # for the user: when pieces turn dynamic only after the scene's end
        pieces.upper = tuple(obj for obj, side in zip(objects, sides) if side > 0)
        pieces.lower = tuple(obj for obj, side in zip(objects, sides) if side < 0)
        pieces.open_outlines = open_outlines  # outlines of the cut left uncapped (an open mesh), per half
        pieces.dropped = dropped  # halves left out as slivers (`SliceOptions.sliver_size`)
        return pieces


def split_into_parts(half: tuple, separate: bool, sliver_size: float = 0.0) -> list[tuple]:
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
    return size / abs(float(np.linalg.det(matrix[:3, :3]))) ** (1.0 / 3.0)


def _is_sliver(mesh: MeshData, sliver_size: float) -> bool:
    return mesh.num_faces == 0 or float(np.linalg.norm(np.ptp(mesh.positions, axis=0))) < sliver_size


def build_fragments(source, parts, info, matrix: np.ndarray, *, collections=None, parented: bool) -> list:
    """One new object per (MeshData, cap faces, cap edges) part, with its origin at its centre of mass.

    Returns (object, world-space volume) pairs: a part's own volume when it is
    closed, its convex hull's when it is open (`core.mesh.convex.solid_volume`).
    All or nothing: if one part fails, the objects made before it are removed again.
    """
    scale = abs(float(np.linalg.det(matrix[:3, :3])))
    made = []
    try:
        for data, cap_faces, cap_edges in parts:
            centered, center, volume = _recentered(data)
            volume = solid_volume(data, hull_volume, own_volume=volume)
            if fragments.keeps_modifiers(info):  # the kept modifiers work about the source's origin
                centered, center = data, np.zeros(3)
            mesh = mesh_io.write_mesh(centered, fragments.fragment_name(source), info, cap_faces, cap_edges)
            fragment = fragments.create_fragment(
                source,
                mesh,
                centered,
                Matrix((matrix @ translation(center)).tolist()),
                parented=parented,
                collections=collections,
                info=info,
            )
            made.append((fragment, volume * scale))
    except Exception:
        for fragment, _ in made:
            fragments.remove_object(fragment)
        raise
    return made


def projected_uv_maps(obj: bpy.types.Object, data: MeshData, choice) -> list[str] | None:
    """The UV maps of `data` that get the cap projection, for `SliceOptions.cap_uv_maps` (None: all)."""
    if choice == "ALL":
        return None
    if choice != "RENDER":
        return [choice] if isinstance(choice, str) else list(choice)
    uv_maps = [name for name, attribute in data.attributes.items() if attribute.is_uv_map]
    layers = obj.data.uv_layers if obj.type == "MESH" else None
    render = next((layer.name for layer in layers if layer.active_render), None) if layers else None
    return [render] if render in uv_maps else uv_maps[:1]


def fragment_collections(source: bpy.types.Object, scene: bpy.types.Scene) -> list:
    """The source's collections but the rigid body world's, which a piece joins when it becomes a body."""
    world = scene.rigidbody_world
    physics_collections = {world.collection, world.constraints} if world is not None else set()
    return [c for c in source.users_collection if c not in physics_collections] or [scene.collection]


def piece_bodies(source, made: list, options: SliceOptions) -> tuple[rigid_bodies.RigidBodyOptions, list[float]]:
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


def check_sliceable(obj) -> None:
    """Raise SliceError naming why `obj` cannot be cut."""
    if obj is None:
        raise SliceError("no object given")
    if obj.type not in mesh_io.MESH_LIKE_TYPES:
        raise SliceError(f"{obj.name} is {mesh_io.type_phrase(obj)}, which has no mesh to cut")
    if obj.library is not None:
        raise SliceError(f"{obj.name} is linked from a library and cannot be changed")
    reason = fragments.uncuttable_reason(obj)
    if reason:
        raise SliceError(reason)


def _recentered(half: MeshData) -> tuple[MeshData, np.ndarray, float]:
    """The half moved so its centre of mass is at the origin (Blender spins a body about its origin)."""
    volume, center = volume_and_center(half)
    # trusted: the slicer built and checked this half; moving it changes no index
    moved = replace(half, positions=(half.positions - center).astype(half.positions.dtype), trusted=True)
    return moved, center, abs(volume)
