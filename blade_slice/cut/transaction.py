"""A cut's changes to the scene, all or nothing."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from types import TracebackType
from typing import TypeVar

import bpy

from . import fragments
from .cap_material import default_cap_material, existing_cap_material
from .errors import SliceError, named_error

Kept = TypeVar("Kept", bound=Sequence["bpy.types.Object"])


class CutTransaction:
    """A cut's changes to the scene, all or nothing: slice, blade mode and shatter make pieces inside one.

        with CutTransaction(source, options.cap_material) as cut:
            material = cut.cap_material()  # the shared "Blade Cap" material, made on first use
            pieces = cut.keep([...])  # the new objects

    If anything fails inside, the objects it keeps are removed, so is a cap
    material it made that nothing uses, and any callbacks given to
    `on_failure` run; a ValueError comes out as a SliceError naming the source.
    """

    def __init__(self, source: bpy.types.Object, cap_material: bpy.types.Material | None) -> None:
        self.source_name = source.name
        self._given_material = cap_material
        self._new_material: bpy.types.Material | None = None
        self._kept: list[bpy.types.Object] = []
        self._undo: list[Callable[[], object]] = []

    def cap_material(self) -> bpy.types.Material:
        if self._given_material is not None:
            return self._given_material
        material = existing_cap_material()
        if material is None:
            material = self._new_material = default_cap_material()
        return material

    def keep(self, made: Kept) -> Kept:
        """Objects to remove if the cut fails; returns `made`."""
        self._kept.extend(made)
        return made

    def on_failure(self, callback: Callable[[], object]) -> None:
        self._undo.append(callback)

    def __enter__(self) -> CutTransaction:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        if error is None:
            return
        for obj in self._kept:
            fragments.remove_object(obj)
        for callback in reversed(self._undo):
            callback()
        if self._new_material is not None and self._new_material.users == 0:
            bpy.data.materials.remove(self._new_material)
        if isinstance(error, ValueError) and not isinstance(error, SliceError):
            raise named_error(self.source_name, error) from None
