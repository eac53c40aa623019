"""How attribute values follow the geometry through a cut.

Floats are interpolated along the cut edge; integers and booleans are taken
from the nearer end, since a blend of two material indices or two flags means
nothing; unit vectors (custom normals) are renormalized after blending.
"""

from __future__ import annotations

import numpy as np

from ..mesh.mesh_data import Attribute


def blend(attr: Attribute, a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Values at fraction `t` from rows `a` to rows `b` of `attr.data`."""
    data = attr.data
    # `take` gathers rows faster than indexing by an array does, to the same values.
    at_a, at_b = data.take(a, axis=0), data.take(b, axis=0)
    if attr.is_discrete:
        return np.where(_column(t < 0.5, data), at_a, at_b)
    lo = at_a.astype(np.float64)
    mixed = lo + _column(t, data) * (at_b.astype(np.float64) - lo)
    if attr.is_normal:
        mixed = normalized(mixed)
    return mixed.astype(data.dtype)


def defaults(attr: Attribute, count: int) -> np.ndarray:
    """Values for elements that have no source (cap faces, new edges): zero, as Blender fills them."""
    return np.zeros((count,) + attr.data.shape[1:], dtype=attr.data.dtype)


def normalized(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


def _column(values: np.ndarray, like: np.ndarray) -> np.ndarray:
    return values[:, None] if like.ndim == 2 else values
