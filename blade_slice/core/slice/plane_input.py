"""The cut's numeric arguments, checked and put in the form the slicer computes with.

Anything that is not an array of real numbers (a complex number, a dict, a string, None) is refused with a
ValueError naming the argument, as bad values are.
"""

from __future__ import annotations

import math

import numpy as np

from ..mesh.mass import column_ranges

# A normal shorter than this has no direction worth trusting.
_SHORTEST_NORMAL = 1e-12
# How many vertices the mesh's centre is taken from.
_CENTRE_SAMPLES = 1024
# Coordinates below this cannot overflow in the projection onto the plane (its products of a few terms), so it
# needs neither numpy's error state (3.5 us to set and restore) nor a finiteness check.
_NO_OVERFLOW = 1e150


def real_array(value: object, name: str, shape: tuple[int, ...], what: str) -> np.ndarray:
    """`value` as finite float64 numbers of `shape` (flat input of the right size is taken too)."""
    array = _as_array(value)
    if array.dtype.kind not in "iuf" or array.size != math.prod(shape):
        raise ValueError(f"{name} must be {what}, got {_shown(value)}")
    array = array.astype(np.float64).reshape(shape)
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be {what}, got {array.tolist()}")
    return array


def positive_number(value: object, name: str) -> float:
    """`value` as a positive finite float."""
    array = _as_array(value)
    if array.ndim != 0 or array.dtype.kind not in "iuf" or not 0.0 < float(array) < np.inf:
        raise ValueError(f"{name} must be a positive number, got {_shown(value)}")
    return float(array)


def unit_normal(value: object) -> np.ndarray:
    """`plane_normal` at unit length; scaled by its largest component first, so that no length overflows."""
    normal = real_array(value, "plane_normal", (3,), "3 finite numbers")
    largest = float(np.abs(normal).max())
    scaled = normal / largest if largest > 0 else normal
    length = math.sqrt(float(scaled @ scaled))
    if largest * length < _SHORTEST_NORMAL:
        raise ValueError("plane_normal has zero length; a plane needs a direction")
    return scaled / length


def nearest_plane_point(positions: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The point of the plane nearest the mesh's centre: a point given far along the plane would cost the cut
    the precision of every coordinate measured from it.

    The centre is that of the bounding box of every k-th vertex, about a thousand of them: any point inside
    the mesh's extent keeps the cut's precision, and the whole box would cost a few per cent of a cut.
    """
    if not len(positions):
        return point
    sample = positions[:: max(1, len(positions) // _CENTRE_SAMPLES)]
    low, high = column_ranges(sample)
    centre = 0.5 * low.astype(np.float64) + 0.5 * high  # halves first: no overflow
    if all(abs(value) < _NO_OVERFLOW for value in centre.tolist() + point.tolist()):  # (NaN fails too)
        return centre - (centre @ normal - point @ normal) * normal
    with np.errstate(over="ignore", invalid="ignore"):
        projected = centre - (centre @ normal - point @ normal) * normal
    return projected if np.isfinite(projected).all() else point


def _as_array(value: object) -> np.ndarray:
    """`value` as an array; ragged nesting, which numpy refuses, as an array of no numbers."""
    try:
        return np.asarray(value)
    except (TypeError, ValueError):
        return np.asarray(None)


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
