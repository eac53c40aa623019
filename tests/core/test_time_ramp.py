import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from blade_slice.core.motion.time_ramp import ramp_value, ramp_values, smoothstep

levels = st.floats(min_value=-100.0, max_value=100.0, allow_nan=False)
lengths = st.integers(min_value=1, max_value=500)


def test_smoothstep_ends_middle_and_clamping():
    assert smoothstep(0.0) == 0.0
    assert smoothstep(1.0) == 1.0
    assert smoothstep(0.5) == pytest.approx(0.5)
    assert smoothstep(-3.0) == 0.0
    assert smoothstep(7.0) == 1.0


def test_smoothstep_is_flat_at_both_ends():
    h = 1e-4
    assert smoothstep(h) / h < 1e-3
    assert (1.0 - smoothstep(1.0 - h)) / h < 1e-3
    assert (smoothstep(0.5 + h) - smoothstep(0.5 - h)) / (2 * h) == pytest.approx(1.5, rel=1e-6)


def test_ramp_from_one_to_a_tenth_over_eight_frames():
    values = ramp_values(1.0, 0.1, 8)
    assert len(values) == 9
    assert values[0] == 1.0 and values[-1] == 0.1
    assert values[4] == pytest.approx(0.55)
    steps = [b - a for a, b in zip(values, values[1:])]
    assert all(step < 0 for step in steps)
    # eases: the first and last steps are the smallest, the middle ones the largest
    assert abs(steps[0]) < abs(steps[3]) and abs(steps[-1]) < abs(steps[4])


def test_ramp_value_holds_outside_the_ramp():
    assert ramp_value(2.0, 5.0, 10, -4) == 2.0
    assert ramp_value(2.0, 5.0, 10, 0) == 2.0
    assert ramp_value(2.0, 5.0, 10, 10) == 5.0
    assert ramp_value(2.0, 5.0, 10, 99) == 5.0


def test_one_frame_ramp_jumps_at_once():
    assert ramp_values(1.0, 0.25, 1) == [1.0, 0.25]


@pytest.mark.parametrize("frames", [0, -2, 2.5, True])
def test_bad_lengths_are_refused(frames):
    with pytest.raises(ValueError, match="frames"):
        ramp_values(1.0, 0.1, frames)


@pytest.mark.parametrize("start, goal", [(math.nan, 1.0), (1.0, math.inf)])
def test_non_finite_ends_are_refused(start, goal):
    with pytest.raises(ValueError, match="finite"):
        ramp_value(start, goal, 5, 2)


@given(levels, levels, lengths)
def test_values_stay_between_the_ends_and_move_one_way(start, goal, frames):
    values = ramp_values(start, goal, frames)
    low, high = min(start, goal), max(start, goal)
    assert values[0] == start and values[-1] == goal
    assert all(low - 1e-9 <= v <= high + 1e-9 for v in values)
    direction = math.copysign(1.0, goal - start)
    assert all((b - a) * direction >= -1e-9 for a, b in zip(values, values[1:]))


@given(levels, levels, lengths, st.integers(min_value=0, max_value=500))
def test_ramp_back_mirrors_ramp_there(start, goal, frames, elapsed):
    there = ramp_value(start, goal, frames, elapsed)
    back = ramp_value(goal, start, frames, frames - elapsed)
    assert there == pytest.approx(back, abs=1e-9 * (1 + abs(start) + abs(goal)))
