"""Rigid-body motion for the physics hand-off: velocity from poses, the separation impulse, free flight.

Quaternions are (w, x, y, z) arrays, as Blender stores them. Free flight is
stepped the way Bullet steps a free body, substep by substep, so a piece that
rides its keyed flight and is then handed to Bullet carries on seamlessly (see
docs/physics.md).
"""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class Flight:
    """A free body's state at the end of each frame: index 0 is the start, then one row per step."""

    locations: np.ndarray  # (n + 1, 3)
    quaternions: np.ndarray  # (n + 1, 4)
    velocities: np.ndarray  # (n + 1, 3)
    angular_velocities: np.ndarray  # (n + 1, 3)


def free_flight(
    location: np.ndarray,
    quaternion: np.ndarray,
    velocity: np.ndarray,
    angular_velocity: np.ndarray,
    steps: np.ndarray,
    *,
    gravity: np.ndarray,
    linear_damping: float,
    angular_damping: float,
    substeps: int,
) -> Flight:
    """Fly a free body through frames of `steps` seconds each, as Bullet steps it.

    Each frame is `substeps` equal substeps of dt. Per substep Bullet damps
    the velocity by (1 - damping)^dt, adds gravity x dt, then moves the body
    by velocity x dt; the spin axis stays put (no torque), so the turn is the
    angle swept about it. Worked out in closed form with cumulative sums: no
    loop over substeps.
    """
    steps = np.asarray(steps, dtype=np.float64)
    if steps.ndim != 1 or not (np.isfinite(steps).all() and (steps >= 0.0).all()):
        raise ValueError("frame steps must be finite and not negative")
    if substeps < 1:
        raise ValueError(f"substeps must be at least 1, got {substeps}")
    dt = np.repeat(steps / substeps, substeps)  # every substep, in order
    decay = np.exp(np.log1p(-min(linear_damping, 1.0 - 1e-12)) * dt)  # (1 - d)^dt
    spin_decay = np.exp(np.log1p(-min(angular_damping, 1.0 - 1e-12)) * dt)
    # v[k+1] = decay[k] v[k] + g dt[k]  =>  v[k] = P[k] (v0 + g sum_{j<k} dt[j] / P[j+1]), P[k] = prod_{j<k} decay[j]
    kept = np.concatenate(([1.0], np.cumprod(decay)))
    gained = np.concatenate(([0.0], np.cumsum(dt / kept[1:])))
    v = kept[:, None] * (
        np.asarray(velocity, dtype=np.float64) + np.asarray(gravity, dtype=np.float64) * gained[:, None]
    )
    x = np.asarray(location, dtype=np.float64) + np.concatenate(
        (np.zeros((1, 3)), np.cumsum(v[1:] * dt[:, None], axis=0))
    )
    spin_kept = np.concatenate(([1.0], np.cumprod(spin_decay)))
    angular = np.asarray(angular_velocity, dtype=np.float64)
    swept = np.concatenate(([0.0], np.cumsum(spin_kept[1:] * dt)))  # angle / |w0|
    frame_ends = np.arange(0, len(dt) + 1, substeps)
    turns = quat_from_rotation_vector(angular * swept[frame_ends, None])
    quaternions = quat_multiply(turns, np.asarray(quaternion, dtype=np.float64))
    return Flight(x[frame_ends], quaternions, v[frame_ends], angular * spin_kept[frame_ends, None])


def continuous_quaternions(quaternions: np.ndarray) -> np.ndarray:
    """The same rotations with signs flipped where needed, so that keys between them turn the short way."""
    q = np.array(quaternions, dtype=np.float64)
    if len(q) > 1:
        flips = np.concatenate(([False], np.einsum("ij,ij->i", q[1:], q[:-1]) < 0.0))
        q[np.cumsum(flips) % 2 == 1] *= -1.0
    return q


def resting_on_floor(flight: Flight, lowest_center: float) -> Flight:
    """The flight with its centre kept at or above `lowest_center` (world z), as if it met a floor there.

    A piece of a resting prop flies on a keyed path that Bullet does not see:
    without a floor it would sink through what the prop stood on. On the floor
    it keeps sliding as it did (no friction until Bullet takes over).
    """
    below = flight.locations[:, 2] < lowest_center
    if not below.any():
        return flight
    locations = flight.locations.copy()
    velocities = flight.velocities.copy()
    locations[below, 2] = lowest_center
    velocities[below, 2] = 0.0
    return Flight(locations, flight.quaternions, velocities, flight.angular_velocities)
