"""The sidebar says when the simulation shows the run the artist cut in, and lets them simulate it again."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, cast

import bpy

from ..physics import live_run
from .panels import BladeSubpanel, layout_of

if TYPE_CHECKING:
    from bpy.stub_internal.rna_enums import OperatorReturnItems


class BLADE_OT_simulate_again(bpy.types.Operator):
    """Stop keeping the run played live: the next playback from the start simulates every frame again"""

    bl_idname = "blade.simulate_again"
    bl_label = "Simulate Again"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.scene is not None and live_run.is_kept(context.scene)

    def execute(self, context: bpy.types.Context) -> set[OperatorReturnItems]:
        scene = cast(bpy.types.Scene, context.scene)
        live_run.release(scene)
        self.report({"INFO"}, "The simulation runs again from its first frame on the next playback from the start")
        return {"FINISHED"}


class VIEW3D_PT_blade_live_run(BladeSubpanel):
    """Shown while the rigid body cache keeps a run with cuts in it (docs/physics.md, "Keeping the live run")."""

    bl_label = "Live Run"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.scene is not None and live_run.kept_frames(context.scene) is not None

    def draw(self, context: bpy.types.Context) -> None:
        scene = cast(bpy.types.Scene, context.scene)
        frames = live_run.kept_frames(scene)
        if frames is None:
            return
        layout = layout_of(self)
        column = layout.column(align=True)
        column.label(text=f"Frames {frames[0]}-{frames[1]} replay as played live", icon="PINNED")
        if live_run.goes_on(scene):
            column.label(text="Playing on from there simulates on")
        else:
            column.label(text=f"After frame {frames[1]} the pieces hold:", icon="INFO")
            column.label(text="Bullet lost its state (file reopened, undo)")
        layout.operator(BLADE_OT_simulate_again.bl_idname, icon="FILE_REFRESH")


classes = (BLADE_OT_simulate_again, VIEW3D_PT_blade_live_run)
_register_classes: Callable[[], None]
_unregister_classes: Callable[[], None]
# fake-bpy-module has the factory return None, not the two functions.
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)  # type: ignore[misc]


def register() -> None:
    _register_classes()


def unregister() -> None:
    _unregister_classes()
