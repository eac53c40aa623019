"""`blade.shatter`: pre-fracture every selected mesh into pieces: repeated planes or Voronoi cells.

The cuts run in the core on arrays (`core.fracture`); Blender objects are made
only once every cut is done, so cancelling (Esc) leaves the scene untouched.
Interactively the cuts run a few at a time on a timer, with the progress
shown; from a script or the command line `execute` runs them in one go.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from mathutils import Vector

from ..core.fracture.fracture import MAX_RECURSION, FractureOptions, fracture_steps
from ..core.fracture.planes import ShatterOptions
from ..core.mesh.ragged import corners_of_faces
from ..core.mesh.transforms import as_matrix, transform_points
from ..mesh import mesh_io
from ..physics import collision_shapes, glue, handoff, rigid_bodies
from ..ui.operators import SliceProps
from . import events, fragments, point_sources
from .cap_material import cap_slot_index, existing_cap_material
from .errors import errors_named, named_error
from .slicing import (
    CutTransaction,
    SliceError,
    SliceOptions,
    build_fragments,
    check_sliceable,
    fragment_collections,
    local_size,
    piece_bodies,
    projected_uv_maps,
    read_mesh_to_cut,
    ready_for_physics,
    split_into_parts,
)

STEP_SECONDS = 0.05  # work per timer tick, so the UI stays responsive


@dataclass(frozen=True)
class OutputOptions:
    """Where a shatter's pieces go and what they carry besides the cut's own options.

    - `collection`: the collection to put the pieces in (made if missing); "" puts them in the source's.
    - `interior_group`: the name of a vertex group holding the cap faces' vertices; "" makes none.
    - `sharp_edges`: mark the caps' outlines sharp (they are always UV seams).
    - `glue`: the breaking threshold of Fixed constraints between touching pieces; 0 glues nothing.
    """

    collection: str = ""
    interior_group: str = ""
    sharp_edges: bool = True
    glue: float = 0.0


def shatter_object(
    obj,
    pieces: int = ShatterOptions.pieces,
    *,
    context=None,
    on_cut=None,
    seed: int = ShatterOptions.seed,
    jitter: float = ShatterOptions.jitter,
    min_size: float = ShatterOptions.min_size,
    view_direction=None,
    start_deactivated: bool = False,
    fracture: FractureOptions | None = None,
    output: OutputOptions | None = None,
    **slice_options,
) -> list:
    """Shatter `obj` into pieces, new objects; returns them.

    `fracture` chooses the pattern and its options (world-space lengths), `output` where the pieces go and
    what they carry. `on_cut(done, total)` is called after each cut or cell. Keyword options beyond the
    shatter's own are those of `SliceOptions`. Raises SliceError when the object cannot be cut; the scene is
    then unchanged.
    """
    return shatter_objects(
        [obj],
        pieces,
        context=context,
        on_cut=on_cut,
        seed=seed,
        jitter=jitter,
        min_size=min_size,
        view_direction=view_direction,
        start_deactivated=start_deactivated,
        fracture=fracture,
        output=output,
        **slice_options,
    )


def shatter_objects(objects, pieces: int = ShatterOptions.pieces, *, context=None, on_cut=None, **options) -> list:
    """`shatter_object` for several objects with the same options; returns every piece. Each object is read
    and its cuts made before any object changes: an object that cannot be cut leaves the scene unchanged."""
    context = context or bpy.context
    settings, fracture, output, slice_options = _split_options(pieces, options)
    shatters = [Shatter(context, obj, settings, slice_options, fracture, output) for obj in objects]
    made = []
    for shatter in shatters:
        shatter.advance(on_cut=None if on_cut is None else lambda done, s=shatter: on_cut(done, s.total))
    for shatter in shatters:
        made += shatter.make_pieces(context)
    return made


def _split_options(pieces: int, options: dict):
    fracture = options.pop("fracture", None) or FractureOptions()
    output = options.pop("output", None) or OutputOptions()
    names = ("seed", "jitter", "min_size", "view_direction", "start_deactivated")
    shatter = {name: options.pop(name) for name in names if name in options}
    return ShatterOptions(pieces, **shatter), fracture, output, SliceOptions(**options)


class Shatter:
    """One shatter of one object: prepare, step the cuts, then make the pieces."""

    def __init__(
        self,
        context,
        obj,
        settings: ShatterOptions,
        options: SliceOptions,
        fracture: FractureOptions | None = None,
        output: OutputOptions | None = None,
    ):
        fracture = fracture or FractureOptions()
        self.output = output or OutputOptions()
        check_sliceable(obj)
        if options.physics:
            with errors_named(obj.name):
                handoff.check_world(context.scene)
        elif self.output.glue > 0:
            raise SliceError(f"{obj.name}: glue holds rigid bodies together: turn Physics on, or Glue off")
        if not (np.isfinite(self.output.glue) and self.output.glue >= 0):
            raise SliceError(f"the glue's breaking threshold must be a non-negative number, got {self.output.glue}")
        self.obj, self.name, self.settings, self.options = obj, obj.name, settings, options
        depsgraph = context.evaluated_depsgraph_get()
        data, self.info = read_mesh_to_cut(obj, depsgraph, self.options.use_evaluated)
        self.matrix = as_matrix(np.array(obj.matrix_world))
        if data.num_faces == 0:
            raise SliceError(f"{obj.name} has no faces to cut")
        linear = self.matrix[:3, :3]
        determinant = abs(float(np.linalg.det(linear)))
        if determinant < 1e-30:
            raise SliceError(f"{obj.name}: the object's transform is singular (a zero scale); it cannot be cut")
        scale = determinant ** (1.0 / 3.0)  # world lengths to object lengths, on average over the axes
        min_size = settings.min_size / scale
        if settings.pieces > 1 and np.linalg.norm(np.ptp(data.positions, axis=0)) < min_size:
            raise SliceError(f"{obj.name} is smaller than the minimum piece size {settings.min_size:g}")
        # The shared material is made only once the pieces are, so a cancelled shatter leaves no trace.
        self.source_materials = [slot.material for slot in obj.material_slots]
        self.cap_index = cap_slot_index(self.source_materials, self.options.cap_material or existing_cap_material())
        view = None
        if settings.view_direction is not None:
            view = np.linalg.solve(linear, np.asarray(settings.view_direction, dtype=np.float64))  # into object space
        inverse = np.linalg.inv(self.matrix)
        cursor = tuple(transform_points(inverse, np.array([context.scene.cursor.location]))[0])
        local = replace(
            fracture, margin=fracture.margin / scale, cursor_radius=fracture.cursor_radius / scale, cursor=cursor
        )
        with errors_named(obj.name):
            self.steps = fracture_steps(
                data,
                replace(settings, min_size=min_size, view_direction=view),
                local,
                source_points=self._source_points(context, depsgraph, fracture.source, inverse),
                separate_parts=self.options.separate_parts,
                cap=self.options.cap,
                cap_material_index=self.cap_index,
                cap_uv=self.options.cap_uv,
                cap_uv_size=self.options.cap_uv_size,
                uv_matrix=self.matrix,
                cap_uv_maps=projected_uv_maps(obj, data, self.options.cap_uv_maps),
            )
        self.result = None
        self.dropped = 0  # pieces left out as slivers (`SliceOptions.sliver_size`)
        self.done, self.total = 0, max(settings.pieces - (fracture.pattern == "PLANES"), 0)

    def _source_points(self, context, depsgraph, source: str, inverse: np.ndarray) -> np.ndarray | None:
        if source == "PARTICLES":
            points = point_sources.particle_points(self.obj, depsgraph)
        elif source == "PENCIL":
            points = point_sources.pencil_points(context.scene)
        else:
            return None
        return transform_points(inverse, points) if len(points) else points

    def advance(self, seconds: float | None = None, on_cut=None) -> bool:
        """Make cuts for about `seconds` (all of them with None); True once every cut is made.

        `on_cut(done)` is called after each cut. A cut that cannot be made raises SliceError.
        """
        began = time.perf_counter()
        while True:
            try:
                self.done, self.total = next(self.steps)
            except StopIteration as finished:
                self.result = finished.value
                return True
            except ValueError as error:
                raise named_error(self.obj.name, error) from None
            if on_cut is not None:
                on_cut(self.done)
            if seconds is not None and time.perf_counter() - began > seconds:
                return False

    def cancel(self) -> None:
        self.steps.close()

    def make_pieces(self, context) -> list:
        """The Blender objects for the finished pieces, in the output collection."""
        obj, scene = self.obj, context.scene
        if len(self.result.pieces) < 2 <= self.settings.pieces:
            raise SliceError(f"{obj.name}: no plane through it splits it")
        # Pieces that start deactivated get no kinematic hand-off: it would wake them.
        launched = self.options.physics and not self.settings.start_deactivated
        if launched:
            ready_for_physics(scene)
        with CutTransaction(obj, self.options.cap_material) as transaction:
            collections = self._collections(scene, transaction)
            info = replace(
                self.info,
                materials=tuple(
                    fragments.fragment_materials(self.source_materials, transaction.cap_material(), self.cap_index)
                ),
            )
            sliver_size = local_size(self.options.sliver_size, self.matrix)
            pieces_parts = [
                split_into_parts((p.mesh, p.cap_faces, p.cap_edges), self.options.separate_parts, sliver_size)
                for p in self.result.pieces
            ]
            self.dropped = sum(not piece_parts for piece_parts in pieces_parts)
            parts = [part for piece_parts in pieces_parts for part in piece_parts]
            if not parts:
                size = self.options.sliver_size
                raise SliceError(f"{obj.name}: every piece is smaller than the sliver size {size:g} m")
            contacts = _part_contacts(self.result.contacts, [len(piece_parts) for piece_parts in pieces_parts])
            made = transaction.keep(
                build_fragments(
                    obj, parts, info, self.matrix, collections=collections, parented=not self.options.physics
                )
            )
            objects = [fragment for fragment, _ in made]
            for fragment, (mesh, cap_faces, cap_edges) in zip(objects, parts):
                self._mark_caps(fragment, mesh, cap_faces, cap_edges)
            if self.options.physics:
                body_options, masses = piece_bodies(obj, made, self.options)
                if launched:
                    # In the simulation from this frame: a replay shows the whole object before it.
                    motion = handoff.source_motions([obj], scene)[0]
                    pieces = [handoff.Piece(fragment, 1.0, mass) for fragment, mass in zip(objects, masses)]
                    handoff.launch_pieces(scene, obj, pieces, (0.0, 0.0, 1.0), 0.0, motion, body_options)
                else:
                    for fragment, mass in zip(objects, masses):
                        rigid_bodies.make_fragment_body(
                            scene, fragment, mass, body_options, start_deactivated=True, place=False
                        )
                    collision_shapes.place_helpers(scene)
                if self.output.glue > 0 and contacts:
                    rigid_bodies.ensure_rigid_body_world(scene)
                    name = f"{collections[0].name} Glue"
                    transaction.keep(glue.glue_pieces(scene, objects, contacts, self.output.glue, name))
        fragments.adopt_children(obj, objects)
        if not launched:
            fragments.retire_source(obj, self.options.keep_source, context)
        elif not self.options.keep_source and scene.frame_current <= scene.rigidbody_world.point_cache.frame_start:
            # Shattered on the simulation's first frame: no frame before it shows the whole object again.
            fragments.remove_object(obj)
        return objects

    def _collections(self, scene, transaction: CutTransaction) -> list:
        name = self.output.collection
        if not name:
            return fragment_collections(self.obj, scene)
        collection = bpy.data.collections.get(name)
        if collection is None:
            collection = bpy.data.collections.new(name)
            scene.collection.children.link(collection)
            transaction.on_failure(lambda: bpy.data.collections.remove(collection))
        return [collection]

    def _mark_caps(self, fragment, mesh, cap_faces: np.ndarray, cap_edges: np.ndarray) -> None:
        if self.output.interior_group:
            corners, _, _ = corners_of_faces(mesh.face_offsets, cap_faces)
            vertices = np.unique(mesh.corner_verts[corners]).tolist()
            group = fragment.vertex_groups.get(self.output.interior_group)
            if group is None:
                group = fragment.vertex_groups.new(name=self.output.interior_group)
            group.add(vertices, 1.0, "REPLACE")
        if not self.output.sharp_edges and len(cap_edges):
            sharp = fragment.data.attributes.get("sharp_edge")
            if sharp is not None:
                values = np.zeros(len(fragment.data.edges), dtype=bool)
                sharp.data.foreach_get("value", values)
                values[cap_edges] = False
                sharp.data.foreach_set("value", values)
                fragment.data.update()


PATTERN_ITEMS = (
    ("PLANES", "Planes", "Repeated cuts through each piece's centre at random orientations: looks sliced"),
    ("VORONOI", "Voronoi", "Cells around points from the source, as Cell Fracture makes them: looks broken"),
)
SOURCE_ITEMS = (
    ("RANDOM", "Random", "Points spread through the object's volume (its bounds for an open mesh)"),
    ("VERTS", "Own Vertices", "The object's own vertices"),
    ("PARTICLES", "Particles", "The particles of the object's particle systems"),
    ("PENCIL", "Grease Pencil", "The points of the scene's annotation and grease pencil strokes"),
    ("CURSOR", "3D Cursor", "Points concentrated near the 3D cursor: small pieces there, large ones away"),
)
ORDER_ITEMS = (
    ("RANDOM", "Random", "Pieces in a random order"),
    ("SMALL", "Smallest", "The smallest pieces first"),
    ("BIG", "Biggest", "The biggest pieces first"),
    ("CURSOR", "Near Cursor", "The pieces nearest the 3D cursor first"),
)
_FRACTURE, _OUTPUT = FractureOptions(), OutputOptions()
DEFAULT_GLUE_THRESHOLD = 10.0  # Blender's own default breaking threshold


class BLADE_OT_shatter(SliceProps, bpy.types.Operator):
    """Break the selected objects into pieces, by repeated plane cuts or into Voronoi cells, ready to simulate"""

    bl_idname = "blade.shatter"
    bl_label = "Shatter"
    bl_options = {"REGISTER", "UNDO"}

    pieces: IntProperty(
        name="Pieces",
        description="Voronoi: exactly this many cells when the source has enough points. Planes: the target "
        f"(a piece that falls apart gives more). Default {ShatterOptions.pieces}",
        default=ShatterOptions.pieces,
        min=2,
        soft_max=256,
        max=4096,
    )
    seed: IntProperty(
        name="Seed",
        description=f"The same seed gives the same pieces. Default {ShatterOptions.seed}",
        default=ShatterOptions.seed,
        min=0,
    )
    pattern: EnumProperty(
        name="Pattern", description="How the object breaks. Default Planes", items=PATTERN_ITEMS, default="PLANES"
    )
    source: EnumProperty(
        name="Point Source",
        description="Where the Voronoi cells' points come from. Default Random",
        items=SOURCE_ITEMS,
        default=_FRACTURE.source,
    )
    noise: FloatProperty(
        name="Noise",
        description="Moves each Voronoi point at random by up to this fraction of the object's size. Default 0",
        default=_FRACTURE.noise,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    cursor_radius: FloatProperty(
        name="Cursor Spread",
        description="How far from the 3D cursor its points spread (a standard deviation, world units). "
        f"Default {_FRACTURE.cursor_radius:g} m",
        default=_FRACTURE.cursor_radius,
        min=0.0,
        subtype="DISTANCE",
        unit="LENGTH",
    )
    margin: FloatProperty(
        name="Margin",
        description="A gap between neighbouring Voronoi cells (world units); each cell shrinks by half. Default 0",
        default=_FRACTURE.margin,
        min=0.0,
        soft_max=0.1,
        subtype="DISTANCE",
        unit="LENGTH",
    )
    jitter: FloatProperty(
        name="Jitter",
        description="Planes: how far cuts may stray from each piece's centre of mass, as a fraction of its "
        f"half-size. Default {ShatterOptions.jitter:g}",
        default=ShatterOptions.jitter,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    min_size: FloatProperty(
        name="Minimum Size",
        description="Pieces smaller than this (bounding-box diagonal, world units) are not cut again. Default 0",
        default=ShatterOptions.min_size,
        min=0.0,
        subtype="DISTANCE",
        unit="LENGTH",
    )
    align_to_view: BoolProperty(
        name="Align to View",
        description="Planes: every cut contains the view direction, like blade-mode strokes. Default off",
    )
    recursion: IntProperty(
        name="Recursion",
        description="How many times pieces are broken again into Voronoi cells. Default 0",
        default=_FRACTURE.recursion,
        min=0,
        max=MAX_RECURSION,
    )
    recursion_pieces: IntProperty(
        name="Recursion Pieces",
        description=f"Cells each piece broken again becomes. Default {_FRACTURE.recursion_pieces}",
        default=_FRACTURE.recursion_pieces,
        min=2,
        soft_max=64,
        max=4096,
    )
    recursion_chance: FloatProperty(
        name="Recursion Chance",
        description=f"The chance of each piece to be broken again (0 to 1). Default {_FRACTURE.recursion_chance:g}",
        default=_FRACTURE.recursion_chance,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    recursion_order: EnumProperty(
        name="Recursion Order",
        description="Which pieces are broken again first (with a limit). Default Random",
        items=ORDER_ITEMS,
        default=_FRACTURE.recursion_order,
    )
    recursion_limit: IntProperty(
        name="Recursion Limit",
        description="At most this many pieces are broken again per level; 0: no limit. Default 0",
        default=_FRACTURE.recursion_limit,
        min=0,
    )
    collection: StringProperty(
        name="Collection",
        description="The collection the pieces go to, made if it does not exist. Default: empty, the "
        "source's own collection",
        default=_OUTPUT.collection,
    )
    interior_group: StringProperty(
        name="Interior Vertex Group",
        description="A vertex group of this name holds the vertices of the cut faces. Default: empty, none",
        default=_OUTPUT.interior_group,
    )
    sharp_edges: BoolProperty(
        name="Sharp Edges",
        description="Mark the outlines of the cut faces sharp. Default on",
        default=_OUTPUT.sharp_edges,
    )
    use_glue: BoolProperty(
        name="Glue",
        description="Hold touching pieces together with breakable Fixed constraints (needs Physics). Default off",
    )
    glue_threshold: FloatProperty(
        name="Glue Strength",
        description="The impulse (N s) in one simulation step that breaks a glue constraint (Blender's breaking "
        "threshold); a hanging piece of m kg pulls about m x 9.8 / (frame rate x substeps). "
        f"Default {DEFAULT_GLUE_THRESHOLD:g}",
        default=DEFAULT_GLUE_THRESHOLD,
        min=0.0,
        soft_max=1000.0,
    )
    start_deactivated: BoolProperty(
        name="Passive Until Hit",
        description="Pieces rest where they are until something hits them. Default off",
    )

    @classmethod
    def poll(cls, context):
        if context.mode != "OBJECT":
            cls.poll_message_set("Shatter works in Object Mode")
            return False
        if not _targets(context):
            cls.poll_message_set("Select the mesh objects to shatter")
            return False
        return True

    def execute(self, context):
        shatters = self._start(context)
        if shatters is None:
            return {"CANCELLED"}
        window_manager = context.window_manager
        window_manager.progress_begin(0, max(_total(shatters), 1))
        try:
            before = 0
            for shatter in shatters:
                shatter.advance(on_cut=lambda done, before=before: window_manager.progress_update(before + done))
                before += shatter.total
        except SliceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        else:
            return self._finish(context, shatters)
        finally:
            window_manager.progress_end()

    def invoke(self, context, event):
        shatters = self._start(context)
        if shatters is None:
            return {"CANCELLED"}
        self._shatters, self._current = shatters, 0
        window_manager = context.window_manager
        window_manager.progress_begin(0, max(_total(shatters), 1))
        self._timer = window_manager.event_timer_add(0.01, window=context.window)
        window_manager.modal_handler_add(self)
        if context.area is not None:
            context.area.header_text_set("Shattering… Esc to cancel")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        shatters = self._shatters
        if event.type == "ESC":
            done = sum(s.done for s in shatters)
            self.cancel(context)
            self.report({"INFO"}, f"Shatter cancelled after {done} of {_total(shatters)} cuts; nothing changed")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        try:
            finished = shatters[self._current].advance(STEP_SECONDS)
        except SliceError as error:
            self.cancel(context)
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        context.window_manager.progress_update(sum(s.done for s in shatters))
        if finished:
            self._current += 1
        if self._current < len(shatters):
            return {"RUNNING_MODAL"}
        self._stop(context)
        return self._finish(context, shatters)

    def _start(self, context):
        self._started = time.perf_counter()  # the report gives the whole call's time, not only the cuts'
        view = None
        if self.align_to_view:
            if context.region_data is None:
                self.report({"ERROR"}, "Aligning the cuts to the view needs a 3D viewport")
                return None
            view = tuple(context.region_data.view_rotation @ Vector((0.0, 0.0, -1.0)))
        settings = ShatterOptions(self.pieces, self.seed, self.jitter, self.min_size, view, self.start_deactivated)
        fracture = FractureOptions(
            pattern=self.pattern,
            source=self.source,
            noise=self.noise,
            margin=self.margin,
            recursion=self.recursion,
            recursion_chance=self.recursion_chance,
            recursion_order=self.recursion_order,
            recursion_limit=self.recursion_limit,
            recursion_pieces=self.recursion_pieces,
            cursor_radius=self.cursor_radius,
        )
        output = OutputOptions(
            self.collection, self.interior_group, self.sharp_edges, self.glue_threshold if self.use_glue else 0.0
        )
        targets = _targets(context)
        try:
            options = self.slice_options(context)
            return [Shatter(context, obj, settings, options, fracture, output) for obj in targets]
        except (SliceError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return None

    def cancel(self, context) -> None:
        """Drop the cuts made so far; Blender calls this too when it ends the modal (a file is loaded)."""
        for shatter in self._shatters:
            shatter.cancel()
        self._stop(context)

    def _stop(self, context) -> None:
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        if context.area is not None:
            context.area.header_text_set(None)

    def _finish(self, context, shatters: list[Shatter]):
        made = []
        try:
            for shatter in shatters:
                made += shatter.make_pieces(context)
        except (SliceError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        for obj in context.view_layer.objects:
            obj.select_set(False)
        for obj in made:
            obj.select_set(True)
        if made:
            context.view_layer.objects.active = made[0]
        seconds = time.perf_counter() - self._started
        glued = sum(len(s.result.contacts) for s in shatters) if self.use_glue and self.physics else 0
        objects = f"{len(shatters)} objects" if len(shatters) > 1 else shatters[0].name
        self.report(
            {"INFO"},
            f"Shattered {objects} into {len(made)} pieces in {seconds:.2f} s" + (f", {glued} glued" if glued else ""),
        )
        dropped = sum(s.dropped for s in shatters)
        if dropped:
            self.report({"INFO"}, f"Note: {dropped} pieces smaller than the Sliver Size dropped")
        return {"FINISHED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(self, "pattern")
        layout.prop(self, "pieces")
        layout.prop(self, "seed")
        voronoi = self.pattern == "VORONOI"
        col = layout.column()
        col.active = voronoi
        col.prop(self, "source")
        sub = col.column()
        sub.active = voronoi and self.source == "CURSOR"
        sub.prop(self, "cursor_radius")
        col.prop(self, "noise")
        col.prop(self, "margin")
        col = layout.column()
        col.active = not voronoi
        col.prop(self, "jitter")
        col.prop(self, "align_to_view")
        layout.prop(self, "min_size")
        layout.prop(self, "recursion")
        col = layout.column()
        col.active = self.recursion > 0
        for name in ("recursion_pieces", "recursion_chance", "recursion_order", "recursion_limit"):
            col.prop(self, name)
        layout.prop(self, "collection")
        layout.prop(self, "interior_group")
        layout.prop(self, "sharp_edges")
        layout.prop(self, "use_glue")
        sub = layout.column()
        sub.active = self.use_glue
        sub.prop(self, "glue_threshold")
        layout.prop(self, "start_deactivated")
        self.draw_slice_settings(layout)


def _targets(context) -> list:
    """The objects to shatter: every selected object with a mesh, and the active one."""
    chosen = [obj for obj in context.selected_objects if obj.type in mesh_io.MESH_LIKE_TYPES]
    active = context.active_object
    if active is not None and active.type in mesh_io.MESH_LIKE_TYPES and active not in chosen:
        chosen.insert(0, active)
    return chosen


def _total(shatters: list[Shatter]) -> int:
    return sum(shatter.total for shatter in shatters)


classes = (BLADE_OT_shatter,)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register_classes()
    events.add_slice_listener(glue.break_glue)


def unregister() -> None:
    events.remove_slice_listener(glue.break_glue)
    _unregister_classes()


def _part_contacts(contacts: list[tuple[int, int]], part_counts: list[int]) -> list[tuple[int, int]]:
    """Contacts between pieces as contacts between their parts' objects: a piece is its first part (the
    core gives one part per piece; a sliver dropped takes its contacts with it)."""
    first = np.concatenate([[0], np.cumsum(part_counts)[:-1]]).astype(int)
    return [(int(first[a]), int(first[b])) for a, b in contacts if part_counts[a] and part_counts[b]]
