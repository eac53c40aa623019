"""Keys written straight into F-curves, in bulk, on Blender 4.2 and 5.x alike.

Going through the F-curve keeps a property's update function out of it (for
rigid body settings it touches the Bullet body at once), and writing many keys
with `foreach_set` costs what one key costs.
"""

from __future__ import annotations

from typing import cast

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
    anim = id_data.animation_data
    if anim is None or anim.action is None:
        return None
    curves = compat.action_fcurves(anim)
    return None if curves is None else curves.find(data_path, index=index)


def ensure_fcurve(id_data: Animated, data_path: str, index: int = 0) -> bpy.types.FCurve:
    """The F-curve of `data_path[index]`, made (with the action) if missing. The action is `id_data`'s own."""
    anim = id_data.animation_data or id_data.animation_data_create()
    if anim.action is None:
        anim.action = bpy.data.actions.new(f"{id_data.name}Action")
    ensure_own_action(id_data)
    return find_fcurve(id_data, data_path, index) or compat.new_fcurve(anim, id_data, data_path, index)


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
    """Key `data_path[index]` to `values` at `frames`; keys already on the curve in that frame range go.

    `frames` must be increasing. With `replace_after` every key after the
    first frame goes, not only those up to the last. The property itself is not set.
    """
    frames = np.asarray(frames, dtype=np.float64).reshape(-1)
    values = np.broadcast_to(np.asarray(values, dtype=np.float64), frames.shape)
    if len(frames) == 0:
        return
    curve = ensure_fcurve(id_data, data_path, index)
    points = curve.keyframe_points
    old = np.empty((len(points), 2), dtype=np.float32)
    points.foreach_get("co", old.ravel())
    old_interpolation = np.empty(len(points), dtype=np.int32)
    points.foreach_get("interpolation", old_interpolation)
    outside = old[:, 0] < frames[0] - 0.5
    if not replace_after:
        outside |= old[:, 0] > frames[-1] + 0.5
    keys = np.concatenate((old[outside], np.column_stack((frames, values)))).astype(np.float32)
    kinds = np.concatenate((old_interpolation[outside], np.full(len(frames), _INTERPOLATION[interpolation], np.int32)))
    order = np.argsort(keys[:, 0], kind="stable")
    points.clear()
    points.add(len(keys))
    points.foreach_set("co", keys[order].ravel())
    points.foreach_set("interpolation", kinds[order])
    curve.update()


def key_switch(
    id_data: Animated, data_path: str, frame: int, value: float, index: int = 0, *, for_good: bool = False
) -> None:
    """Keep the value the property has at frame-1 until then and switch to `value` at `frame`.

    With `for_good` the keys after `frame` go too, so the value stays from then on.
    """
    curve = find_fcurve(id_data, data_path, index)
    before = curve.evaluate(frame - 1) if curve is not None else _current_value(id_data, data_path, index)
    key_values(
        id_data, data_path, [frame - 1, frame], [before, float(value)], "CONSTANT", index, replace_after=for_good
    )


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
