"""Keys written straight into F-curves, in bulk, on Blender 4.2 and 5.x alike.

Going through the F-curve keeps a property's update function out of it (for
rigid body settings it touches the Bullet body at once), and writing many keys
with `foreach_set` costs what one key costs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import bpy
import numpy as np
from numpy.typing import ArrayLike

from .. import compat

# The datablocks the add-on keys: the ID types that carry animation data are many, and `ID` itself has none.
Animated = bpy.types.Object | bpy.types.Scene

_INTERPOLATION = {
    item.identifier: item.value
    for item in cast(bpy.types.EnumProperty, bpy.types.Keyframe.bl_rna.properties["interpolation"]).enum_items
}


def find_fcurve(id_data: Animated, data_path: str, index: int = 0) -> bpy.types.FCurve | None:
    """The F-curve animating `data_path[index]` of `id_data`, or None."""
    curves = fcurves_of(id_data)
    return None if curves is None else curves.find(data_path, index=index)


def fcurves_of(id_data: Animated) -> Any:
    """The F-curves animating `id_data` (None when it has no action, or its action no slot for it): to find
    several, look this up once."""
    anim = id_data.animation_data
    return None if anim is None else compat.action_fcurves(anim)


def ensure_own_action(id_data: Animated) -> None:
    """Give `id_data` a copy of its action if another datablock uses it too, so keys go to it alone.

    A linked duplicate (Alt D) of a keyed prop shares its action: keying the
    cut into it would hide the duplicate too.
    """
    anim = id_data.animation_data
    if anim is None or anim.action is None:
        return
    action = anim.action
    if action.users - (1 if action.use_fake_user else 0) > 1:
        compat.assign_action(anim, action.copy())


@dataclass(frozen=True)
class CurveKeys:
    """Keys for the F-curve of `data_path[index]`: `values` at `frames` (increasing), with `interpolation`.

    Keys already on the curve in that frame range go; with `replace_after`,
    every key after the first frame goes, not only those up to the last.
    """

    data_path: str
    frames: ArrayLike
    values: ArrayLike
    interpolation: str = "LINEAR"
    index: int = 0
    replace_after: bool = False


def key_values(
    id_data: Animated,
    data_path: str,
    frames: ArrayLike,
    values: ArrayLike,
    interpolation: str = "LINEAR",
    index: int = 0,
    *,
    replace_after: bool = False,
) -> None:
    """Key `data_path[index]` to `values` at `frames` (see `CurveKeys`). The property itself is not set."""
    key_curves(id_data, [CurveKeys(data_path, frames, values, interpolation, index, replace_after)])


def key_curves(id_data: Animated, curves: Sequence[CurveKeys]) -> None:
    """Write the keys of several F-curves of `id_data` at once; the properties themselves are not set.

    The action's curves are looked up once, and a curve without keys gets its
    keys in one `add` and one `foreach_set` per field: keying a new piece's
    launch this way costs a sixth of keying its curves one by one (docs/physics.md).
    """
    curves = [keys for keys in curves if np.size(keys.frames)]
    if not curves:
        return
    anim = id_data.animation_data or id_data.animation_data_create()
    if anim.action is None:
        anim.action = bpy.data.actions.new(f"{id_data.name}Action")
    ensure_own_action(id_data)
    existing = compat.action_fcurves(anim)
    for keys in curves:
        curve = existing.find(keys.data_path, index=keys.index) if existing is not None else None
        if curve is None:
            curve = compat.new_fcurve(anim, id_data, keys.data_path, keys.index)
            if existing is None:  # a new action's slot exists from its first curve on
                existing = compat.action_fcurves(anim)
        _write_keys(curve, keys)


def _write_keys(curve: bpy.types.FCurve, keys: CurveKeys) -> None:
    frames = np.asarray(keys.frames, dtype=np.float64).reshape(-1)
    new = np.empty((len(frames), 2), dtype=np.float32)
    new[:, 0] = frames
    new[:, 1] = keys.values  # one value for every frame, or one each
    kinds = np.full(len(frames), _INTERPOLATION[keys.interpolation], np.int32)
    points = curve.keyframe_points
    if len(points):
        old = np.empty((len(points), 2), dtype=np.float32)
        points.foreach_get("co", old.ravel())
        old_kinds = np.empty(len(points), dtype=np.int32)
        points.foreach_get("interpolation", old_kinds)
        outside = old[:, 0] < frames[0] - 0.5
        if not keys.replace_after:
            outside |= old[:, 0] > frames[-1] + 0.5
        order = np.argsort(np.concatenate((old[outside, 0], new[:, 0])), kind="stable")
        new = np.concatenate((old[outside], new))[order]
        kinds = np.concatenate((old_kinds[outside], kinds))[order]
        points.clear()
    points.add(len(new))
    points.foreach_set("co", new.ravel())
    points.foreach_set("interpolation", kinds)
    curve.update()


def key_switch(
    id_data: Animated, data_path: str, frame: int, value: float, index: int = 0, *, for_good: bool = False
) -> None:
    """Keep the value the property has at frame-1 until then and switch to `value` at `frame`.

    With `for_good` the keys after `frame` go too, so the value stays from then on.
    """
    key_curves(id_data, [switch_keys(id_data, data_path, frame, value, index, for_good=for_good)])


def switch_keys(
    id_data: Animated, data_path: str, frame: int, value: float, index: int = 0, *, for_good: bool = False
) -> CurveKeys:
    """The keys of `key_switch`, to write with others in one `key_curves`."""
    curve = find_fcurve(id_data, data_path, index)
    before = curve.evaluate(frame - 1) if curve is not None else _current_value(id_data, data_path, index)
    return CurveKeys(data_path, [frame - 1, frame], [before, float(value)], "CONSTANT", index, replace_after=for_good)


def remove_keys_after(id_data: Animated, data_path: str, frame: float, index: int = 0) -> None:
    """Delete the keys of `data_path[index]` on frames after `frame`."""
    curve = find_fcurve(id_data, data_path, index)
    if curve is None:
        return
    for point in reversed(curve.keyframe_points):
        if point.co.x > frame:
            curve.keyframe_points.remove(point)
    curve.update()


def _current_value(id_data: Animated, data_path: str, index: int) -> float:
    owner_path, _, name = data_path.rpartition(".")
    owner = id_data.path_resolve(owner_path) if owner_path else id_data
    value = getattr(owner, name)
    return float(value[index] if hasattr(value, "__len__") else value)
