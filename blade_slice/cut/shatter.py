"""`blade.shatter`: pre-fracture every selected mesh into pieces: repeated planes or Voronoi cells.

The cuts run in the core on arrays (`core.fracture`); Blender objects are made
only once every cut is done, so cancelling (Esc) leaves the scene untouched.
Interactively the cuts run a few at a time on a timer, with the progress
shown; from a script or the command line `execute` runs them in one go.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from mathutils import Vector

from ..core import MeshData
from ..core.fracture.fracture import MAX_RECURSION, FractureOptions, FractureResult, fracture_steps
from ..core.fracture.planes import ShatterOptions
from ..core.mesh.ragged import corners_of_faces
from ..core.mesh.transforms import transform_points
from ..mesh import mesh_io
from ..physics import collision_shapes, glue, handoff, rigid_bodies
from ..physics.motion_record import Motion
from ..ui import timed_steps
from ..ui.operators import SliceProps
from . import events, fragments, pipeline, point_sources
from .errors import SliceError, errors_named
from .slicing import SliceOptions
from .transaction import CutTransaction

if TYPE_CHECKING:
    from bpy.stub_internal.rna_enums import OperatorReturnItems

OnCut = Callable[[int, int], object]  # (cuts done, cuts in all) after each cut of an object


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
    obj: bpy.types.Object,
    pieces: int = ShatterOptions.pieces,
    *,
    context: bpy.types.Context | None = None,
    on_cut: OnCut | None = None,
    seed: int = ShatterOptions.seed,
    jitter: float = ShatterOptions.jitter,
    min_size: float = ShatterOptions.min_size,
    view_direction: Sequence[float] | None = None,
    start_deactivated: bool = False,
    fracture: FractureOptions | None = None,
    output: OutputOptions | None = None,
    **slice_options: Any,
) -> list[bpy.types.Object]:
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


def shatter_objects(
    objects: Sequence[bpy.types.Object],
    pieces: int = ShatterOptions.pieces,
    *,
    context: bpy.types.Context | None = None,
    on_cut: OnCut | None = None,
    **options: Any,
) -> list[bpy.types.Object]:
    """`shatter_object` for several objects with the same options; returns every piece. Each object is read
    and its cuts made before any object changes: an object that cannot be cut leaves the scene unchanged."""
    context = context or bpy.context
    settings, fracture, output, slice_options = _split_options(pieces, options)
    shatters = [Shatter(context, obj, settings, slice_options, fracture, output) for obj in objects]
    for shatter in shatters:
        shatter.advance(on_cut=None if on_cut is None else _with_total(on_cut, shatter))
    return make_pieces(context, shatters)


def make_pieces(
    context: bpy.types.Context, shatters: Sequence[Shatter], select: bool = False
) -> list[bpy.types.Object]:
    """The Blender objects for every finished shatter's pieces; returns them all, selected if `select`.

    One depsgraph update at the end places every helper, gives the glue its constraints and drops the removed
    sources: each update after a link rebuilds relations through every object of the file (docs/speed.md, "A cut
    in a big file"). So every source's motion is found first: an animated one's by stepping frames, which nothing
    may do while helpers wait. A shatter that fails leaves the scene as the shatters before it made it.
    """
    for shatter in shatters:
        shatter.check_splits()
    scene = pipeline.scene_of(context)
    launched = [shatter for shatter in shatters if shatter.launched]
    motions: dict[Shatter, Motion] = {}
    if launched:
        pipeline.ready_for_physics(scene)
        motions = dict(zip(launched, handoff.source_motions([shatter.obj for shatter in launched], scene)))
    made: list[bpy.types.Object] = []
    glued: list[glue.Glue] = []
    try:
        with collision_shapes.placing_once():
            for shatter in shatters:
                pieces, glue_made = shatter.make_own_pieces(context, motions.get(shatter))
                made += pieces
                glued += [glue_made] if glue_made is not None else []
            if select:
                pipeline.select(context, made)  # before the update, which then evaluates the selection too
    finally:
        if context.view_layer is not None:
            context.view_layer.update()  # the removals, and the glue's constraints; no cost if the placement ran it
        for pending in glued:
            pending.fix()
    return made


def _with_total(on_cut: OnCut, shatter: Shatter) -> Callable[[int], object]:
    return lambda done: on_cut(done, shatter.total)


def _split_options(
    pieces: int, options: dict[str, Any]
) -> tuple[ShatterOptions, FractureOptions, OutputOptions, SliceOptions]:
    fracture = options.pop("fracture", None) or FractureOptions()
    output = options.pop("output", None) or OutputOptions()
    names = ("seed", "jitter", "min_size", "view_direction", "start_deactivated")
    shatter = {name: options.pop(name) for name in names if name in options}
    return ShatterOptions(pieces, **shatter), fracture, output, SliceOptions(**options)


class Shatter:
    """One shatter of one object through the cut pipeline: prepared here, its cuts stepped, then its pieces made."""

    def __init__(
        self,
        context: bpy.types.Context,
        obj: bpy.types.Object | None,
        settings: ShatterOptions,
        options: SliceOptions,
        fracture: FractureOptions | None = None,
        output: OutputOptions | None = None,
    ) -> None:
        fracture = fracture or FractureOptions()
        self.output = output or OutputOptions()
        self.source = source = pipeline.prepare(obj, context, options)
        self.obj, self.name, self.settings, self.options = source.obj, source.name, settings, options
        scene = pipeline.scene_of(context)
        if options.physics:
            with errors_named(self.name):
                handoff.check_world(scene)
        elif self.output.glue > 0:
            raise SliceError(f"{self.name}: glue holds rigid bodies together: turn Physics on, or Glue off")
        if not (np.isfinite(self.output.glue) and self.output.glue >= 0):
            raise SliceError(f"the glue's breaking threshold must be a non-negative number, got {self.output.glue}")
        if source.data.num_faces == 0:
            raise SliceError(f"{self.name} has no faces to cut")
        linear = source.matrix[:3, :3]
        determinant = abs(float(np.linalg.det(linear)))
        if determinant < 1e-30:
            raise SliceError(f"{self.name}: the object's transform is singular (a zero scale); it cannot be cut")
        scale = determinant ** (1.0 / 3.0)  # world lengths to object lengths, on average over the axes
        min_size = settings.min_size / scale
        if settings.pieces > 1 and np.linalg.norm(np.ptp(source.data.positions, axis=0)) < min_size:
            raise SliceError(f"{self.name} is smaller than the minimum piece size {settings.min_size:g}")
        view = None
        if settings.view_direction is not None:
            # into object space
            view = tuple(np.linalg.solve(linear, np.asarray(settings.view_direction, dtype=np.float64)))
        inverse = np.linalg.inv(source.matrix)
        cursor = tuple(transform_points(inverse, np.array([scene.cursor.location]))[0])
        local = replace(
            fracture, margin=fracture.margin / scale, cursor_radius=fracture.cursor_radius / scale, cursor=cursor
        )
        points = self._source_points(context, fracture.source, inverse)
        self.steps = fracture_steps(
            source.data,
            replace(settings, min_size=min_size, view_direction=view),
            local,
            source_points=points,
            separate_parts=options.separate_parts,
            **source.core_options(options),
        )
        self.result: FractureResult | None = None
        self.dropped = 0  # pieces left out as slivers (`SliceOptions.sliver_size`)
        self.done, self.total = 0, max(settings.pieces - (fracture.pattern == "PLANES"), 0)

    def _source_points(self, context: bpy.types.Context, source: str, inverse: np.ndarray) -> np.ndarray | None:
        if source == "PARTICLES":
            points = point_sources.particle_points(self.obj, context.evaluated_depsgraph_get())
        elif source == "PENCIL":
            points = point_sources.pencil_points(pipeline.scene_of(context))
        else:
            return None
        return transform_points(inverse, points) if len(points) else points

    def advance(self, seconds: float | None = None, on_cut: Callable[[int], object] | None = None) -> bool:
        """Make cuts for about `seconds` (all of them with None); True once every cut is made.

        `on_cut(done)` is called after each cut. A cut that cannot be made raises SliceError.
        """

        def counted(step: tuple[int, int]) -> None:
            self.done, self.total = step
            if on_cut is not None:
                on_cut(self.done)

        with errors_named(self.name):
            finished, result = timed_steps.run_for(self.steps, seconds, counted)
        if finished:
            self.result = result
        return finished

    def cuts(self) -> Generator[int, None, None]:
        """The cuts one at a time, yielding how many are made (for `timed_steps`)."""
        while not self.advance(0.0):
            yield self.done

    def cancel(self) -> None:
        self.steps.close()

    @property
    def launched(self) -> bool:
        """Whether the pieces join the simulation at this frame: pieces that start deactivated get no kinematic
        hand-off, it would wake them."""
        return self.options.physics and not self.settings.start_deactivated

    def check_splits(self) -> None:
        """SliceError if the finished cuts left the object whole when pieces were asked for."""
        assert self.result is not None, "make_pieces before the cuts are made"
        if len(self.result.pieces) < 2 <= self.settings.pieces:
            raise SliceError(f"{self.name}: no plane through it splits it")

    def make_pieces(self, context: bpy.types.Context) -> list[bpy.types.Object]:
        """The Blender objects for the finished pieces, in the output collection (`make_pieces` of this one)."""
        return make_pieces(context, [self])

    def make_own_pieces(
        self, context: bpy.types.Context, motion: Motion | None
    ) -> tuple[list[bpy.types.Object], glue.Glue | None]:
        """This shatter's pieces and glue, launched with the source's `motion`, inside `make_pieces`: the glue
        waits for an update, and so do the helpers and the removed source."""
        obj, source, scene = self.obj, self.source, pipeline.scene_of(context)
        assert self.result is not None, "make_pieces before the cuts are made"
        pending = None
        with CutTransaction(obj, pipeline.cap_material_of(self.options)) as transaction:
            collections = self._collections(scene, transaction)
            pieces = [(p.mesh, p.cap_faces, p.cap_edges) for p in self.result.pieces]
            made = pipeline.materialize(transaction, source, pieces, self.options, collections)
            self.dropped = made.dropped
            for fragment, (mesh, cap_faces, cap_edges) in zip(made.objects, made.parts):
                self._mark_caps(fragment, mesh, cap_faces, cap_edges)
            if self.options.physics:
                # Launched, in the simulation from this frame: a replay shows the whole object before it.
                launch = pipeline.Launch(motion) if motion is not None else None
                pipeline.give_bodies(scene, source, made, self.options, launch)
                contacts = _part_contacts(self.result.contacts, made.part_counts)
                if self.output.glue > 0 and contacts:
                    rigid_bodies.ensure_rigid_body_world(scene)
                    name = f"{collections[0].name} Glue"
                    pending = glue.link_glue(scene, made.objects, contacts, self.output.glue, name)
                    transaction.keep(pending.empties)
        pipeline.retire(source, made.objects, self.options, context, self.launched, update_view_layer=False)
        world = scene.rigidbody_world
        first_frame = world is not None and scene.frame_current <= world.point_cache.frame_start
        if self.launched and not self.options.keep_source and first_frame:
            # Shattered on the simulation's first frame: no frame before it shows the whole object again.
            fragments.remove_object(obj, update_view_layer=False)
        return made.objects, pending

    def _collections(self, scene: bpy.types.Scene, transaction: CutTransaction) -> list[bpy.types.Collection]:
        name = self.output.collection
        if not name:
            return pipeline.fragment_collections(self.obj, scene)
        collection = bpy.data.collections.get(name)
        if collection is None:
            collection = bpy.data.collections.new(name)
            scene.collection.children.link(collection)
            transaction.on_failure(lambda: bpy.data.collections.remove(collection))
        return [collection]

    def _mark_caps(
        self, fragment: bpy.types.Object, mesh: MeshData, cap_faces: np.ndarray, cap_edges: np.ndarray
    ) -> None:
        if self.output.interior_group:
            corners, _, _ = corners_of_faces(mesh.face_offsets, cap_faces)
            vertices = np.unique(mesh.corner_verts[corners]).tolist()
            group = fragment.vertex_groups.get(self.output.interior_group)
            if group is None:
                group = fragment.vertex_groups.new(name=self.output.interior_group)
            group.add(vertices, 1.0, "REPLACE")
        if not self.output.sharp_edges and len(cap_edges):
            data = mesh_io.mesh_of(fragment)
            sharp = data.attributes.get("sharp_edge")
            if sharp is not None:
                values = np.zeros(len(data.edges), dtype=bool)
                sharp.data.foreach_get("value", values)
                values[cap_edges] = False
                sharp.data.foreach_set("value", values)
                data.update()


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
    def poll(cls, context: bpy.types.Context) -> bool:
        if context.mode != "OBJECT":
            cls.poll_message_set("Shatter works in Object Mode")
            return False
        if not _targets(context):
            cls.poll_message_set("Select the mesh objects to shatter")
            return False
        return True

    def execute(self, context: bpy.types.Context) -> set[OperatorReturnItems]:
        shatters = self._start(context)
        if shatters is None:
            return {"CANCELLED"}
        window_manager = context.window_manager
        assert window_manager is not None  # a context that runs an operator has one
        window_manager.progress_begin(0, max(_total(shatters), 1))
        try:
            timed_steps.run_for(_cuts(shatters), None, window_manager.progress_update)
        except SliceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        else:
            return self._finish(context, shatters)
        finally:
            window_manager.progress_end()

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[OperatorReturnItems]:
        shatters = self._start(context)
        if shatters is None:
            return {"CANCELLED"}
        self._shatters = shatters
        self._run = timed_steps.TimedModal(_cuts(shatters), _total(shatters), "Shattering… Esc to cancel")
        self._run.start(self, context)
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[OperatorReturnItems]:
        try:
            tick = self._run.tick(context, event)
        except SliceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        if tick == "ESCAPED":
            total = _total(self._shatters)
            self.report({"INFO"}, f"Shatter cancelled after {self._run.done} of {total} cuts; nothing changed")
            return {"CANCELLED"}
        if tick == "RUNNING":
            return {"RUNNING_MODAL"}
        return self._finish(context, self._shatters)

    def _start(self, context: bpy.types.Context) -> list[Shatter] | None:
        self._started = time.perf_counter()  # the report gives the whole call's time, not only the cuts'
        view: tuple[float, ...] | None = None
        if self.align_to_view:
            if context.region_data is None:
                self.report({"ERROR"}, "Aligning the cuts to the view needs a 3D viewport")
                return None
            view = (context.region_data.view_rotation @ Vector((0.0, 0.0, -1.0))).to_tuple()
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

    def cancel(self, context: bpy.types.Context) -> None:
        """Drop the cuts made so far: Blender calls this when it ends the modal itself (a file is loaded)."""
        self._run.stop(context)

    def _finish(self, context: bpy.types.Context, shatters: list[Shatter]) -> set[OperatorReturnItems]:
        try:
            made = make_pieces(context, shatters, select=True)
        except (SliceError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        seconds = time.perf_counter() - self._started
        contacts = sum(len(s.result.contacts) for s in shatters if s.result is not None)
        glued = contacts if self.use_glue and self.physics else 0
        objects = f"{len(shatters)} objects" if len(shatters) > 1 else shatters[0].name
        self.report(
            {"INFO"},
            f"Shattered {objects} into {len(made)} pieces in {seconds:.2f} s" + (f", {glued} glued" if glued else ""),
        )
        dropped = sum(s.dropped for s in shatters)
        if dropped:
            self.report({"INFO"}, f"Note: {dropped} pieces smaller than the Sliver Size dropped")
        return {"FINISHED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        assert layout is not None  # Blender gives an operator's draw its layout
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


def _targets(context: bpy.types.Context) -> list[bpy.types.Object]:
    """The objects to shatter: every selected object with a mesh, and the active one."""
    chosen = [obj for obj in context.selected_objects if obj.type in mesh_io.MESH_LIKE_TYPES]
    active = context.active_object
    if active is not None and active.type in mesh_io.MESH_LIKE_TYPES and active not in chosen:
        chosen.insert(0, active)
    return chosen


def _total(shatters: list[Shatter]) -> int:
    return sum(shatter.total for shatter in shatters)


def _cuts(shatters: list[Shatter]) -> Generator[int, None, None]:
    """Every shatter's cuts one at a time, yielding how many are made in all; closed, it drops them all."""
    try:
        before = 0
        for shatter in shatters:
            for done in shatter.cuts():
                yield before + done
            before += shatter.total
    finally:
        for shatter in shatters:
            shatter.cancel()


classes = (BLADE_OT_shatter,)
_register_classes: Callable[[], None]
_unregister_classes: Callable[[], None]
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)  # type: ignore[misc]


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
