"""Rigid-body motion for the physics hand-off: rotations, velocity from poses, the separation impulse.

Quaternions are (w, x, y, z) arrays, as Blender stores them.
"""

from __future__ import annotations

import numpy as np


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product a*b of (..., 4) quaternions: rotate by b, then by a."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        axis=-1,
    )


def quat_from_rotation_vector(vector: np.ndarray) -> np.ndarray:
    """The (..., 4) quaternion turning by |vector| radians about vector's direction."""
    vector = np.asarray(vector, dtype=np.float64)
    angle = np.linalg.norm(vector, axis=-1, keepdims=True)
    # sin(angle/2)/angle, with its limit 1/2 at 0
    scale = np.where(angle > 1e-12, np.sin(angle / 2) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate((np.cos(angle / 2), vector * scale), axis=-1)


def quat_to_rotation_vector(quaternion: np.ndarray) -> np.ndarray:
    """The rotation vector (axis x angle, the short way round) of (..., 4) unit quaternions."""
    q = np.asarray(quaternion, dtype=np.float64)
    q = np.where(q[..., :1] < 0.0, -q, q)
    sine = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sine, q[..., :1])
    return q[..., 1:] * np.where(sine > 1e-12, angle / np.where(sine > 1e-12, sine, 1.0), 2.0)


def quat_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """The unit quaternion of the rotation in a (3, 3) or (4, 4) matrix whose columns may be scaled."""
    m = np.asarray(matrix, dtype=np.float64)[:3, :3]
    m = m / np.linalg.norm(m, axis=0)
    trace = float(np.trace(m))
    q = np.empty(4)
    if trace > 0.0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q[:] = (s / 4, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 1e-300))
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = s / 4
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    return q / np.linalg.norm(q)


def fit_velocity(locations: np.ndarray, quaternions: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear and angular velocity at the last of 2 or 3 poses taken `steps` seconds apart.

    With three poses the linear velocity is the end slope of the parabola
    through them (steps may differ, as in a slow-motion ramp): the mean over
    the last step lags a falling body by gravity x half a step. The angular
    velocity is the last step's turn over its length, the short way round.
    """
    x = np.asarray(locations, dtype=np.float64)
    h = np.asarray(steps, dtype=np.float64)
    if len(x) not in (2, 3) or len(h) != len(x) - 1 or not (h > 0.0).all():
        raise ValueError(f"need 2 or 3 poses and a positive step between each, got {len(x)} poses, steps {h}")
    if len(x) == 3:
        h1, h2 = h
        linear = (
            x[2] * ((h1 + 2 * h2) / (h2 * (h1 + h2))) - x[1] * ((h1 + h2) / (h1 * h2)) + x[0] * (h2 / (h1 * (h1 + h2)))
        )
    else:
        linear = (x[1] - x[0]) / h[0]
    q = np.asarray(quaternions, dtype=np.float64)
    turn = quat_multiply(q[-1], q[-2] * (1.0, -1.0, -1.0, -1.0))
    return linear, quat_to_rotation_vector(turn) / h[-1]


def velocity_at(points: np.ndarray, center: np.ndarray, linear: np.ndarray, angular: np.ndarray) -> np.ndarray:
    """Velocity of `points` (..., 3) on a body moving with `linear` at `center` and turning with `angular`."""
    return np.asarray(linear) + np.cross(angular, np.asarray(points, dtype=np.float64) - np.asarray(center))


def separation_speeds(masses: np.ndarray, sides: np.ndarray, speed: float) -> np.ndarray:
    """Speed each piece gains along the cut's normal so that the two sides part at `speed`.

    The separation is an equal and opposite impulse between the pieces on the
    +1 side and those on the -1 side: each side's speed change is inversely
    proportional to its mass, the sides' relative speed along the normal is
    `speed` and the pieces' total momentum is unchanged. With pieces on one
    side only there is nothing to push against, and nothing changes.
    """
    masses = np.asarray(masses, dtype=np.float64)
    sides = np.asarray(sides, dtype=np.float64)
    if masses.shape != sides.shape or not (masses > 0.0).all() or not np.isin(sides, (-1.0, 1.0)).all():
        raise ValueError("every piece needs a positive mass and a side of +1 or -1")
    if not (np.isfinite(speed) and speed >= 0.0):
        raise ValueError(f"the separation speed must be a finite number >= 0, got {speed!r}")
    upper, lower = masses[sides > 0].sum(), masses[sides < 0].sum()
    if upper == 0.0 or lower == 0.0:
        return np.zeros_like(masses)
    return np.where(sides > 0, speed * lower, -speed * upper) / (upper + lower)
