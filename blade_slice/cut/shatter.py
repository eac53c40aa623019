"""`blade.shatter`: pre-fracture the active object into N pieces.

The cuts run in the core on arrays (`core.shatter`); Blender objects are made
only once every cut is done, so cancelling (Esc) leaves the scene untouched.
Interactively the cuts run a few at a time on a timer, with the progress
shown; from a script or the command line `execute` runs them in one go.
"""

from __future__ import annotations

import time
from dataclasses import replace

import bpy
import numpy as np
from bpy.props import BoolProperty, FloatProperty, IntProperty
from mathutils import Vector

from ..core.fracture.planes import ShatterOptions, shatter_steps
from ..core.mesh.transforms import as_matrix
from ..physics import collision_shapes, handoff, rigid_bodies
from ..ui.operators import SliceProps
from . import fragments
from .cap_material import cap_slot_index, existing_cap_material
from .slicing import (
    CutTransaction,
    SliceError,
    SliceOptions,
    build_fragments,
    check_sliceable,
    local_size,
    piece_bodies,
    projected_uv_maps,
    read_mesh_to_cut,
    ready_for_physics,
    split_into_parts,
)

STEP_SECONDS = 0.05  # work per timer tick, so the UI stays responsive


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
    **slice_options,
) -> list:
    """Shatter `obj` into `pieces` new objects in a new collection; returns them.

    `on_cut(done, total)` is called after each cut. Keyword options beyond the
    shatter's own are those of `SliceOptions`. Raises SliceError when the
    object cannot be cut; the scene is then unchanged.
    """
    context = context or bpy.context
    settings = ShatterOptions(pieces, seed, jitter, min_size, view_direction, start_deactivated)
    shatter = Shatter(context, obj, settings, SliceOptions(**slice_options))
    shatter.advance(on_cut=None if on_cut is None else lambda done: on_cut(done, shatter.total))
    return shatter.make_pieces(context)


class Shatter:
    """One shatter of one object: prepare, step the cuts, then make the pieces."""

    def __init__(self, context, obj, settings: ShatterOptions, options: SliceOptions):
        check_sliceable(obj)
        if options.physics:
            try:
                handoff.check_world(context.scene)
            except ValueError as error:
                raise SliceError(f"{obj.name}: {error}") from None
        self.obj, self.settings, self.options = obj, settings, options
        data, self.info = read_mesh_to_cut(obj, context.evaluated_depsgraph_get(), self.options.use_evaluated)
        self.matrix = as_matrix(np.array(obj.matrix_world))
        if data.num_faces == 0:
            raise SliceError(f"{obj.name} has no faces to cut")
        linear = self.matrix[:3, :3]
        determinant = abs(float(np.linalg.det(linear)))
        if determinant < 1e-30:
            raise SliceError(f"{obj.name}: the object's transform is singular (a zero scale); it cannot be cut")
        min_size = settings.min_size / determinant ** (1.0 / 3.0)
        if settings.pieces > 1 and np.linalg.norm(np.ptp(data.positions, axis=0)) < min_size:
            raise SliceError(f"{obj.name} is smaller than the minimum piece size {settings.min_size:g}")
        # The shared material is made only once the pieces are, so a cancelled shatter leaves no trace.
        self.source_materials = [slot.material for slot in obj.material_slots]
        self.cap_index = cap_slot_index(self.source_materials, self.options.cap_material or existing_cap_material())
        view = None
        if settings.view_direction is not None:
            view = np.linalg.solve(linear, np.asarray(settings.view_direction, dtype=np.float64))  # into object space
        try:
            self.steps = shatter_steps(
                data,
                settings.pieces,
                seed=settings.seed,
                jitter=settings.jitter,
                min_size=min_size,
                view_direction=view,
                cap=self.options.cap,
                cap_material_index=self.cap_index,
                cap_uv=self.options.cap_uv,
                cap_uv_size=self.options.cap_uv_size,
                uv_matrix=self.matrix,
                cap_uv_maps=projected_uv_maps(obj, data, self.options.cap_uv_maps),
            )
        except ValueError as error:
            raise SliceError(f"{obj.name}: {error}") from None
        self.result = None
        self.dropped = 0  # pieces left out as slivers (`SliceOptions.sliver_size`)
        self.done, self.total = 0, max(settings.pieces - 1, 0)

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
                raise SliceError(f"{self.obj.name}: {error}") from None
            if on_cut is not None:
                on_cut(self.done)
            if seconds is not None and time.perf_counter() - began > seconds:
                return False

    def cancel(self) -> None:
        self.steps.close()

    def make_pieces(self, context) -> list:
        """The Blender objects for the finished pieces, in a new collection beside the source."""
        obj, scene = self.obj, context.scene
        if len(self.result.pieces) < 2 <= self.settings.pieces:
            raise SliceError(f"{obj.name}: no plane through it splits it")
        # Pieces that start deactivated get no kinematic hand-off: it would wake them.
        launched = self.options.physics and not self.settings.start_deactivated
        if launched:
            ready_for_physics(scene)
        parents = obj.users_collection or (scene.collection,)
        with CutTransaction(obj, self.options.cap_material) as transaction:
            collection = bpy.data.collections.new(f"{obj.name}_shattered")
            parents[0].children.link(collection)
            transaction.on_failure(lambda: bpy.data.collections.remove(collection))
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
            made = transaction.keep(
                build_fragments(
                    obj, parts, info, self.matrix, collections=[collection], parented=not self.options.physics
                )
            )
            if self.options.physics:
                body_options, masses = piece_bodies(obj, made, self.options)
                if launched:
                    # In the simulation from this frame: a replay shows the whole object before it.
                    motion = handoff.source_motions([obj], scene)[0]
                    pieces = [handoff.Piece(fragment, 1.0, mass) for (fragment, _), mass in zip(made, masses)]
                    handoff.launch_pieces(scene, obj, pieces, (0.0, 0.0, 1.0), 0.0, motion, body_options)
                else:
                    for (fragment, _), mass in zip(made, masses):
                        rigid_bodies.make_fragment_body(
                            scene, fragment, mass, body_options, start_deactivated=True, place=False
                        )
                    collision_shapes.place_helpers(scene)
        fragments.adopt_children(obj, [fragment for fragment, _ in made])
        if not launched:
            fragments.retire_source(obj, self.options.keep_source, context)
        return [fragment for fragment, _ in made]


class BLADE_OT_shatter(SliceProps, bpy.types.Operator):
    """Cut the active object into pieces by repeated plane cuts, ready to simulate"""

    bl_idname = "blade.shatter"
    bl_label = "Shatter"
    bl_options = {"REGISTER", "UNDO"}

    pieces: IntProperty(
        name="Pieces",
        description="How many pieces to cut the object into",
        default=ShatterOptions.pieces,
        min=2,
        soft_max=256,
        max=4096,
    )
    seed: IntProperty(
        name="Seed", description="The same seed gives the same pieces", default=ShatterOptions.seed, min=0
    )
    jitter: FloatProperty(
        name="Jitter",
        description="How far cuts may stray from each piece's centre of mass",
        default=ShatterOptions.jitter,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    min_size: FloatProperty(
        name="Minimum Size",
        description="Pieces smaller than this are not cut again",
        default=ShatterOptions.min_size,
        min=0.0,
        subtype="DISTANCE",
        unit="LENGTH",
    )
    align_to_view: BoolProperty(
        name="Align to View", description="Every cut contains the view direction, like blade-mode strokes"
    )
    start_deactivated: BoolProperty(
        name="Passive Until Hit", description="Pieces rest where they are until something hits them"
    )

    @classmethod
    def poll(cls, context):
        if context.mode != "OBJECT":
            cls.poll_message_set("Shatter works in Object Mode")
            return False
        if context.active_object is None:
            cls.poll_message_set("Make the object to shatter active")
            return False
        return True

    def execute(self, context):
        shatter = self._start(context)
        if shatter is None:
            return {"CANCELLED"}
        window_manager = context.window_manager
        window_manager.progress_begin(0, max(shatter.total, 1))
        try:
            shatter.advance(on_cut=window_manager.progress_update)
        except SliceError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        else:
            return self._finish(context, shatter)
        finally:
            window_manager.progress_end()

    def invoke(self, context, event):
        shatter = self._start(context)
        if shatter is None:
            return {"CANCELLED"}
        self._shatter = shatter
        window_manager = context.window_manager
        window_manager.progress_begin(0, max(shatter.total, 1))
        self._timer = window_manager.event_timer_add(0.01, window=context.window)
        window_manager.modal_handler_add(self)
        if context.area is not None:
            context.area.header_text_set("Shattering… Esc to cancel")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        shatter = self._shatter
        if event.type == "ESC":
            self.cancel(context)
            self.report({"INFO"}, f"Shatter cancelled after {shatter.done} of {shatter.total} cuts; nothing changed")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        try:
            finished = shatter.advance(STEP_SECONDS)
        except SliceError as error:
            self.cancel(context)
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        context.window_manager.progress_update(shatter.done)
        if not finished:
            return {"RUNNING_MODAL"}
        self._stop(context)
        return self._finish(context, shatter)

    def _start(self, context):
        view = None
        if self.align_to_view:
            if context.region_data is None:
                self.report({"ERROR"}, "Aligning the cuts to the view needs a 3D viewport")
                return None
            view = tuple(context.region_data.view_rotation @ Vector((0.0, 0.0, -1.0)))
        settings = ShatterOptions(self.pieces, self.seed, self.jitter, self.min_size, view, self.start_deactivated)
        try:
            return Shatter(context, context.active_object, settings, self.slice_options(context))
        except (SliceError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return None

    def cancel(self, context) -> None:
        """Drop the cuts made so far; Blender calls this too when it ends the modal (a file is loaded)."""
        self._shatter.cancel()
        self._stop(context)

    def _stop(self, context) -> None:
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        if context.area is not None:
            context.area.header_text_set(None)

    def _finish(self, context, shatter: Shatter):
        try:
            made = shatter.make_pieces(context)
        except (SliceError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        for obj in context.view_layer.objects:
            obj.select_set(False)
        for obj in made:
            obj.select_set(True)
        if made:
            context.view_layer.objects.active = made[0]
        cuts = shatter.result.cut_seconds
        self.report({"INFO"}, f"Shattered into {len(made)} pieces with {len(cuts)} cuts in {sum(cuts):.2f} s")
        if shatter.dropped:
            self.report({"INFO"}, f"Note: {shatter.dropped} pieces smaller than the Sliver Size dropped")
        return {"FINISHED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        for name in ("pieces", "seed", "jitter", "min_size", "align_to_view", "start_deactivated"):
            layout.prop(self, name)
        self.draw_slice_settings(layout)


classes = (BLADE_OT_shatter,)
register, unregister = bpy.utils.register_classes_factory(classes)
