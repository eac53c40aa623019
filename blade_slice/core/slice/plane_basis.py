"""Two axes spanning a plane, the same for every cut with that normal."""

from __future__ import annotations

import numpy as np


def plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit axes spanning the plane of unit `normal`, with `e1 x e2 = normal`.

    They depend on the normal alone, so every cut by the same plane, and every
    later cut of a fragment, projects its cap the same way.
    """
    reference = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = np.cross(reference, normal)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    return e1, e2
