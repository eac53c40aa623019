"""Cut one Blender object by a world-space plane into two new objects.

The plane cut on the cut pipeline (`pipeline`), behind `blade.slice` and blade
mode: Blender mesh -> core arrays -> core halves -> two Blender objects. It is
also the function pipelines call:

    >>> from blade_slice import slice_object
    >>> pieces = slice_object(obj, plane_co=(0, 0, 0), plane_no=(0, 0, 1))
    >>> upper, lower = pieces  # or None when the plane misses

Nothing changes in the scene until both halves exist; if anything fails on the
way, what was made is removed again and the source is left as it was.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import bpy
import numpy as np
from numpy.typing import ArrayLike

from ..core import slice_mesh
from ..core.mesh.transforms import plane_to_local
from ..physics import handoff
from ..physics.motion_record import Motion
from ..ui.preferences import DEFAULT_SEPARATION_SPEED
from . import events, pipeline
from .errors import SliceError, errors_named
from .transaction import CutTransaction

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


def slice_object(
    obj: bpy.types.Object,
    plane_co: ArrayLike,
    plane_no: ArrayLike,
    *,
    context: bpy.types.Context | None = None,
    **options: Any,
) -> Pieces | None:
    """Cut `obj` by the world plane through `plane_co` with normal `plane_no`.

    Returns the new objects as `Pieces`: `(upper, lower)` for the usual two
    (`upper` on the side the normal points to), one per connected part when a
    half falls apart; None when the plane misses the object. Raises
    SliceError when the object cannot be cut. Keyword options are the fields of
    `SliceOptions`. With physics the pieces are rigid bodies in the simulation
    from this frame on (see `handoff`); `pieces.note` says when they turn
    dynamic only after the scene's end.
    """
    return cut_object(obj, plane_co, plane_no, SliceOptions(**options), context=context)


def cut_object(
    obj: bpy.types.Object | None,
    plane_co: ArrayLike,
    plane_no: ArrayLike,
    options: SliceOptions,
    *,
    context: bpy.types.Context | None = None,
    motion: Motion | None = None,
    stroke: pipeline.Stroke | None = None,
) -> Pieces | None:
    """`slice_object` with its options as a `SliceOptions`.

    For cutting several objects at one frame (a blade stroke): `motion` is the
    source's motion found beforehand (`handoff.source_motions`, after
    `ready_for_physics`, which the cut then leaves out: it reads every body of
    the world), `stroke` what the cuts share (`pipeline.Stroke`); given it, the
    cut leaves the view layer's update after removing the source to the
    stroke's end.
    """
    context = context or bpy.context
    point, normal = _checked_plane(plane_co, plane_no)
    scene = pipeline.scene_of(context)
    source = pipeline.prepare(obj, context, options, stroke)
    obj = source.obj
    with errors_named(obj.name):
        local_co, local_no = plane_to_local(source.matrix, point, normal)
        result = slice_mesh(source.data, local_co, local_no, checked=True, **source.core_options(options))
    if result.missed:
        return None

    if options.physics and motion is None:  # a stroke readied the world once, before its motions
        with errors_named(obj.name):
            pipeline.ready_for_physics(scene)
        motion = handoff.source_motions([obj], scene)[0]
    halves = [
        (result.upper, result.upper_cap_faces, result.upper_cap_edges),
        (result.lower, result.lower_cap_faces, result.lower_cap_edges),
    ]
    note = None
    with CutTransaction(obj, pipeline.cap_material_of(options)) as transaction:
        made = pipeline.materialize(
            transaction,
            source,
            halves,
            options,
            pipeline.fragment_collections(obj, scene),
            all_slivers="both halves are",
        )
        sides = [side for side, count in zip((1.0, -1.0), made.part_counts) for _ in range(count)]
        if options.physics:
            assert motion is not None
            launch = pipeline.Launch(motion, normal, options.separation_speed, sides)
            hulls = pipeline.inherited_hulls(source, made, local_co, local_no)
            note = pipeline.give_bodies(scene, source, made, options, launch, hulls)

    pieces = Pieces(made.objects, sides, result.open_chains, made.dropped, note)
    source_name = obj.name  # a cut without physics removes the source
    pipeline.retire(source, made.objects, options, context, launched=options.physics, update_view_layer=stroke is None)
    events.notify_slice(source_name, pieces.upper, pieces.lower, point.tolist(), normal.tolist())
    return pieces


def _checked_plane(plane_co: ArrayLike, plane_no: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The plane's point and unit normal as arrays; SliceError for one that is not a plane."""
    point = np.asarray(plane_co, dtype=np.float64)
    normal = np.asarray(plane_no, dtype=np.float64)
    flat = normal.ravel()
    # np.linalg.norm's own sum and root, and the finite test, on Python floats: each cut of a stroke checks the plane
    length = math.sqrt(flat.dot(flat))
    if not all(map(math.isfinite, (*point.ravel().tolist(), *flat.tolist()))) or length < 1e-12:
        raise SliceError(f"the cutting plane is invalid (point {point.tolist()}, normal {normal.tolist()})")
    return point, normal / length


class Pieces(tuple[bpy.types.Object, ...]):
    """The new objects of one cut, those on the normal's side first; `upper` and `lower` give each side's.

    A half that falls apart (a U cut across both arms) gives a piece per part,
    so a cut gives two pieces or more: `upper, lower = pieces` holds for the
    usual two.
    """

    note: str | None
    upper: tuple[bpy.types.Object, ...]
    lower: tuple[bpy.types.Object, ...]
    open_outlines: int
    dropped: int

    def __new__(
        cls,
        objects: Sequence[bpy.types.Object],
        sides: Sequence[float],
        open_outlines: int = 0,
        dropped: int = 0,
        note: str | None = None,
    ) -> Pieces:
        pieces = super().__new__(cls, objects)
        pieces.note = note  # for the user: when pieces turn dynamic only after the scene's end
        pieces.upper = tuple(obj for obj, side in zip(objects, sides) if side > 0)
        pieces.lower = tuple(obj for obj, side in zip(objects, sides) if side < 0)
        pieces.open_outlines = open_outlines  # outlines of the cut left uncapped (an open mesh), per half
        pieces.dropped = dropped  # halves left out as slivers (`SliceOptions.sliver_size`)
        return pieces
