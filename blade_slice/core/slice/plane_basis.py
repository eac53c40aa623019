"""Two axes spanning a plane, the same for every cut with that normal."""

from __future__ import annotations

import math

import numpy as np


def plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit axes spanning the plane of unit `normal`, with `e1 x e2 = normal`.

    They depend on the normal alone, so every cut by the same plane, and every
    later cut of a fragment, projects its cap the same way. (In Python floats:
    numpy's cross product of two 3-vectors costs more than a small cut's whole cap.)
    """
    n = [float(v) for v in normal]
    reference = [0.0, 0.0, 0.0]
    reference[min(range(3), key=lambda i: abs(n[i]))] = 1.0
    e1 = _cross(reference, n)
    length = math.sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2])
    e1 = [v / length for v in e1]
    return np.array(e1), np.array(_cross(n, e1))


def _cross(a: list[float], b: list[float]) -> list[float]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
