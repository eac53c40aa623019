"""`blade.slice`: cut the selected objects along a world-space plane."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, cast

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, StringProperty
from numpy.typing import ArrayLike

from ..cut import pipeline
from ..cut.errors import SliceError
from ..cut.slicing import DEFAULT_SLIVER_SIZE, SliceOptions, cut_object
from ..physics import collision_shapes, handoff
from ..physics.motion_record import Motion
from .preferences import get_preferences, separation_speed_property

if TYPE_CHECKING:
    from bpy.stub_internal.rna_enums import OperatorReturnItems, WmReportItems

    # What operators report with (`Operator.report`), and what the functions that report take.
    Report = Callable[[set[WmReportItems], str], None]

CAP_UV_ITEMS = (
    ("BOUNDS", "Bounds", "Map the cap's bounding box to the whole 0-1 UV square"),
    ("WORLD", "World", "A fixed world size per UV unit, so texel density matches across fragments"),
)
CAP_UV_MAP_ITEMS = (
    (
        "RENDER",
        "Render Map",
        "Only the UV map textures use gets the cap projection; in the others (a lightmap) "
        "each cap face is a point, so no islands overlap",
    ),
    ("ALL", "All Maps", "Every UV map gets the cap projection"),
)
COLLISION_ITEMS = (
    ("AUTO", "Automatic", "A convex hull of a few hundred points, or convex parts for a concave piece"),
    ("CONVEX_HULL", "Convex Hull", "One hull of a few hundred points: fastest; a concave piece collides as its hull"),
)


class SliceProps:
    """Operator properties shared by every operator that cuts (slice, blade mode, shatter)."""

    cap: BoolProperty(name="Cap", description="Seal each half with faces on the cut", default=True)
    cap_material: StringProperty(
        name="Cap Material",
        description='Material of the cap faces; empty uses the shared "Blade Cap" material',
    )
    cap_uv: EnumProperty(
        name="Cap UVs",
        description="How cap faces get UVs: a planar projection of the cut, fitted to its bounds or at a fixed "
        "world size (default Bounds)",
        items=CAP_UV_ITEMS,
        default="BOUNDS",
    )
    cap_uv_maps: EnumProperty(
        name="Cap UV Maps",
        description="Which UV maps get the cap projection (default: the render map only)",
        items=CAP_UV_MAP_ITEMS,
        default="RENDER",
    )
    cap_uv_size: FloatProperty(
        name="UV Size",
        description="World size of one UV unit on caps, in scene units, for World cap UVs (default 1 m)",
        default=1.0,
        min=1e-4,
        soft_max=100.0,
        subtype="DISTANCE",
    )
    use_evaluated: BoolProperty(
        name="Use Modifiers",
        description="Cut the mesh as shown, with modifiers and shape keys applied",
        default=True,
    )
    keep_source: BoolProperty(
        name="Keep Original",
        description="Hide the original object instead of deleting it",
        default=False,
    )
    physics: BoolProperty(
        name="Physics",
        description="Make the fragments rigid bodies that fly apart",
        default=True,
    )
    separation_speed: separation_speed_property()
    collision_shape: EnumProperty(
        name="Collision",
        description="The shape each piece's rigid body collides as (Automatic by default)",
        items=COLLISION_ITEMS,
        default="AUTO",
    )
    sliver_size: FloatProperty(
        name="Sliver Size",
        description=(
            "Pieces whose bounding box diagonal is shorter join the nearest piece of their half, or are "
            f"dropped when the whole half is that small; 0 keeps every piece (metres, default {DEFAULT_SLIVER_SIZE:g})"
        ),
        default=DEFAULT_SLIVER_SIZE,
        min=0.0,
        soft_max=1.0,
        subtype="DISTANCE",
    )
    separate_parts: BoolProperty(
        name="Separate Parts",
        description="Each connected part of a half becomes a piece of its own (a U cut across both arms gives 3)",
        default=True,
    )

    def slice_options(self, context: bpy.types.Context) -> SliceOptions:
        # A mixin of bpy.types.Operator subclasses: `properties` is the operator's.
        if not cast(bpy.types.Operator, self).properties.is_property_set("separation_speed"):
            self.separation_speed = get_preferences(context).separation_speed
        return SliceOptions(  # raises SliceError for a cap material name that does not exist
            cap=self.cap,
            cap_material=self.cap_material or None,
            cap_uv=self.cap_uv,
            cap_uv_size=self.cap_uv_size,
            use_evaluated=self.use_evaluated,
            keep_source=self.keep_source,
            physics=self.physics,
            separation_speed=self.separation_speed,
            collision_shape=self.collision_shape,
            separate_parts=self.separate_parts,
            sliver_size=self.sliver_size,
            cap_uv_maps=self.cap_uv_maps,
        )

    def draw_slice_settings(self, layout: bpy.types.UILayout) -> None:
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(self, "cap")
        col = layout.column()
        col.active = self.cap
        col.prop_search(self, "cap_material", bpy.data, "materials")
        col.prop(self, "cap_uv")
        col.prop(self, "cap_uv_maps")
        sub = col.column()
        sub.active = self.cap_uv == "WORLD"
        sub.prop(self, "cap_uv_size")
        layout.prop(self, "use_evaluated")
        layout.prop(self, "separate_parts")
        layout.prop(self, "sliver_size")
        layout.prop(self, "keep_source")
        layout.prop(self, "physics")
        col = layout.column()
        col.active = self.physics
        col.prop(self, "separation_speed")
        col.prop(self, "collision_shape")


@collision_shapes.placing_once()  # every body of the stroke placed in one update (docs/speed.md, "A cut in a big file")
def cut_objects(
    context: bpy.types.Context,
    objects: Sequence[bpy.types.Object],
    plane_co: ArrayLike,
    plane_no: ArrayLike,
    options: SliceOptions,
    report: Report,
) -> list[bpy.types.Object]:
    """Cut each object, tell `report(kinds, message)` what happened, select the new fragments; returns them.

    With physics the pieces are rigid bodies in the simulation from this frame on.
    """
    made: list[bpy.types.Object] = []
    missed: list[str] = []
    failed: list[str] = []
    open_meshes: list[str] = []
    slivers: list[str] = []
    notes: set[str] = set()
    cut = 0
    scene = pipeline.scene_of(context)
    motions: list[Motion | None] = [None] * len(objects)
    if options.physics:
        try:
            pipeline.ready_for_physics(scene)  # before the motions: they are read from where Bullet stands
        except SliceError as error:
            report({"WARNING"}, f"Skipped every object: {error}")
            return []
        motions = list(handoff.source_motions(objects, scene))
    stroke = pipeline.Stroke.begin(context)
    try:
        for obj, motion in zip(objects, motions):
            name = obj.name  # a cut without physics removes the source
            options = pipeline.with_shared_cap_material(options)  # found once it exists (the first cut may make it)
            try:
                pieces = cut_object(obj, plane_co, plane_no, options, context=context, motion=motion, stroke=stroke)
            except SliceError as error:
                failed.append(str(error))
                continue
            if pieces is None:
                missed.append(name)
                continue
            made.extend(pieces)
            cut += 1
            if pieces.open_outlines:
                count = pieces.open_outlines
                open_meshes.append(
                    f"{name}: {count} open outline{'s' if count != 1 else ''} left uncapped "
                    "(the mesh is open along the cut)"
                )
            if pieces.dropped:
                count = pieces.dropped
                slivers.append(f"{name}: {count} piece{'s' if count != 1 else ''} smaller than the Sliver Size dropped")
            if pieces.note:
                notes.add(pieces.note)
        pipeline.select(context, made)  # before the update, which then evaluates the selection too
    finally:
        if cut and not options.physics and not options.keep_source and context.view_layer is not None:
            context.view_layer.update()  # once for the sources the cuts removed (`cut_object` in a stroke)
    for note in sorted(notes):
        report({"INFO"}, f"Note: {note}")
    for message in failed:
        report({"WARNING"}, f"Skipped {message}")
    for message in open_meshes:
        report({"WARNING"}, message)
    for message in slivers:
        report({"INFO"}, f"Note: {message}")
    if made:
        summary = f"Cut {cut} object{'s' if cut != 1 else ''} into {len(made)} pieces"
        if missed:
            summary += f"; the plane missed {', '.join(missed)}"
        report({"INFO"}, summary)
    elif missed:
        report({"INFO"}, f"The plane missed {', '.join(missed)}; nothing was cut")
    return made


class BLADE_OT_slice(SliceProps, bpy.types.Operator):
    """Cut the selected objects in two along a plane; each half becomes a new object"""

    bl_idname = "blade.slice"
    bl_label = "Slice"
    bl_options = {"REGISTER", "UNDO"}

    plane_co: FloatVectorProperty(
        name="Plane Point",
        description="A point of the cutting plane, in world space (from a menu: the 3D cursor)",
        subtype="XYZ",
        unit="LENGTH",
        size=3,
    )
    plane_no: FloatVectorProperty(
        name="Plane Normal",
        description="The cutting plane's normal in world space; the upper half lies on its side (default +Z)",
        subtype="DIRECTION",
        size=3,
        default=(0.0, 0.0, 1.0),
    )

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        if context.mode not in {"OBJECT", "EDIT_MESH"}:
            cls.poll_message_set("Slicing works in Object Mode or mesh Edit Mode")
            return False
        if not (context.selected_objects or context.active_object):
            cls.poll_message_set("Select the objects to cut")
            return False
        return True

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[OperatorReturnItems]:
        # From a menu: cut through the 3D cursor, across its Z axis.
        cursor = pipeline.scene_of(context).cursor
        if not self.properties.is_property_set("plane_co"):
            self.plane_co = cursor.location
        if not self.properties.is_property_set("plane_no"):
            self.plane_no = cursor.matrix.col[2].xyz
        return self.execute(context)

    def execute(self, context: bpy.types.Context) -> set[OperatorReturnItems]:
        if not all(map(math.isfinite, (*self.plane_co, *self.plane_no))):
            self.report({"ERROR"}, "The plane point and normal must be finite numbers")
            return {"CANCELLED"}
        if self.plane_no.length < 1e-9:
            self.report({"ERROR"}, "The plane normal has zero length")
            return {"CANCELLED"}
        try:
            options = self.slice_options(context)
        except SliceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        was_editing = context.mode == "EDIT_MESH"
        if was_editing:
            bpy.ops.object.mode_set(mode="OBJECT")  # writes the edit-mode changes into the mesh
        active = context.active_object  # poll made sure of a selected or an active object
        objects = list(context.selected_objects) or ([active] if active is not None else [])
        made = cut_objects(context, objects, tuple(self.plane_co), tuple(self.plane_no), options, self.report)
        if not made and was_editing:  # nothing cut: back to where the artist was
            bpy.ops.object.mode_set(mode="EDIT")
        return {"FINISHED"} if made else {"CANCELLED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        assert layout is not None  # Blender gives an operator's draw its layout
        layout.use_property_split = True
        layout.prop(self, "plane_co")
        layout.prop(self, "plane_no")
        self.draw_slice_settings(layout)


classes = (BLADE_OT_slice,)
register, unregister = bpy.utils.register_classes_factory(classes)  # type: ignore[misc]
