import math

import numpy as np
import pytest

from blade_slice.core.motion.ballistics import (
    fit_velocity,
    quat_from_matrix,
    quat_from_rotation_vector,
    quat_multiply,
    quat_to_rotation_vector,
    separation_speeds,
    velocity_at,
)

G = np.array([0.0, 0.0, -9.81])
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def rotation_matrix(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


@pytest.mark.parametrize(
    "axis, angle", [((0, 0, 1), 0.3), ((1, 2, -1), 2.5), ((1, 0, 0), math.pi - 1e-3), ((0, 1, 1), 0.0)]
)
def test_rotation_vectors_matrices_and_quaternions_agree(axis, angle):
    vector = np.asarray(axis, dtype=float) / np.linalg.norm(axis) * angle
    q = quat_from_rotation_vector(vector)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert quat_to_rotation_vector(q) == pytest.approx(vector, abs=1e-9)
    matrix = rotation_matrix(axis, angle) * np.array([2.0, 0.5, 3.0])  # scaled columns are ignored
    from_matrix = quat_from_matrix(matrix)
    assert abs(np.dot(from_matrix, q)) == pytest.approx(1.0, abs=1e-9)


def test_quaternion_product_composes_rotations():
    a, b = quat_from_rotation_vector([0.0, 0.0, 0.5]), quat_from_rotation_vector([0.0, 0.0, 0.25])
    assert quat_to_rotation_vector(quat_multiply(a, b)) == pytest.approx([0.0, 0.0, 0.75])
    x, z = quat_from_rotation_vector([math.pi / 2, 0, 0]), quat_from_rotation_vector([0, 0, math.pi / 2])
    composed = quat_from_matrix(rotation_matrix((0, 0, 1), math.pi / 2) @ rotation_matrix((1, 0, 0), math.pi / 2))
    assert abs(np.dot(quat_multiply(z, x), composed)) == pytest.approx(1.0)


def test_the_velocity_of_a_falling_body_is_its_end_slope_not_the_mean():
    h1, h2 = 0.04, 0.01  # a slow-motion ramp: steps differ
    v0 = np.array([1.0, -2.0, 3.0])
    t = np.array([0.0, h1, h1 + h2])
    x = v0 * t[:, None] + 0.5 * G * t[:, None] ** 2
    linear, angular = fit_velocity(x, [IDENTITY] * 3, [h1, h2])
    assert linear == pytest.approx(v0 + G * t[-1])
    assert angular == pytest.approx(np.zeros(3))
    mean, _ = fit_velocity(x[1:], [IDENTITY] * 2, [h2])
    assert abs(mean[2] - (v0 + G * t[-1])[2]) > 0.04  # the two-pose mean lags


def test_the_angular_velocity_is_the_turn_the_short_way_round():
    w = np.array([0.0, 3.0, 0.0])
    q = [quat_from_rotation_vector(w * t) for t in (0.0, 0.1, 0.2)]
    q[-1] = -q[-1]  # the same rotation with the other sign
    _, angular = fit_velocity(np.zeros((3, 3)), q, [0.1, 0.1])
    assert angular == pytest.approx(w)


def test_fit_refuses_what_it_cannot_fit():
    with pytest.raises(ValueError, match="2 or 3 poses"):
        fit_velocity(np.zeros((1, 3)), [IDENTITY], [])
    with pytest.raises(ValueError, match="positive step"):
        fit_velocity(np.zeros((2, 3)), [IDENTITY] * 2, [0.0])


def test_velocity_at_follows_the_rigid_field():
    assert velocity_at([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]) == pytest.approx([0, 2, 1])


@pytest.mark.parametrize("masses", [(2.5, 7.5), (1.0, 9.0), (5.0, 5.0)])
def test_separation_is_an_equal_and_opposite_impulse(masses):
    speeds = separation_speeds(masses, [1, -1], 4.0)
    assert speeds[0] - speeds[1] == pytest.approx(4.0)  # relative speed along the normal
    assert np.dot(masses, speeds) == pytest.approx(0.0, abs=1e-12)  # momentum unchanged
    assert speeds[0] * masses[0] == pytest.approx(-speeds[1] * masses[1])


def test_separation_of_many_pieces_moves_each_side_as_one():
    masses, sides = np.array([1.0, 2.0, 3.0, 4.0]), np.array([1, 1, -1, -1])
    speeds = separation_speeds(masses, sides, 2.0)
    assert speeds[0] == speeds[1] and speeds[2] == speeds[3]
    assert speeds[0] - speeds[2] == pytest.approx(2.0)
    assert np.dot(masses, speeds) == pytest.approx(0.0, abs=1e-12)
    assert separation_speeds([1.0, 2.0], [1, 1], 3.0) == pytest.approx([0.0, 0.0])


@pytest.mark.parametrize(
    "masses, sides, speed",
    [
        ((0.0, 1.0), (1, -1), 1.0),
        ((1.0, 1.0), (1, 0), 1.0),
        ((1.0, 1.0), (1, -1), -1.0),
        ((1.0, 1.0), (1, -1), math.nan),
    ],
)
def test_separation_refuses_bad_input(masses, sides, speed):
    with pytest.raises(ValueError):
        separation_speeds(masses, sides, speed)
