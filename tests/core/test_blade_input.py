"""Blade mode's stroke state: drags, clicks, the fixed blade and its turning."""

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from blade_slice.core.view.blade_input import TURN_STEP, BladeInput
from blade_slice.core.view.view_plane import MIN_STROKE_PIXELS

WIDTH, HEIGHT = 1574.0, 954.0
pixels = st.tuples(st.floats(0.0, WIDTH), st.floats(0.0, HEIGHT))
turns = st.lists(st.integers(-5, 5), max_size=12)


def direction(start, end):
    delta = np.subtract(end, start)
    return delta / np.linalg.norm(delta)


def outside_region(point):
    x, y = point
    return not (0.0 < x < WIDTH and 0.0 < y < HEIGHT)


@given(pixels, pixels)
def test_a_drag_is_the_stroke_from_press_to_release(start, end):
    blade = BladeInput(WIDTH, HEIGHT)
    blade.press(*start)
    assert blade.dragging
    stroke = blade.release(*end)
    assert not blade.dragging
    if math.dist(start, end) >= MIN_STROKE_PIXELS:
        assert stroke == (start, end)
    else:  # a click: the fixed blade through where it was released
        assert stroke == blade.fixed_blade()
        assert blade.cursor == end


def test_the_preview_follows_the_drag_then_shows_the_fixed_blade():
    blade = BladeInput(WIDTH, HEIGHT)
    blade.press(100.0, 200.0)
    blade.move(400.0, 250.0)
    assert blade.preview() == ((100.0, 200.0), (400.0, 250.0))
    blade.release(400.0, 250.0)
    assert blade.preview() == blade.fixed_blade()
    assert np.mean(blade.preview(), axis=0) == pytest.approx((400.0, 250.0))


def test_release_without_press_cuts_nothing():
    blade = BladeInput(WIDTH, HEIGHT)
    assert blade.release(10.0, 10.0) is None
    blade.press(10.0, 10.0)
    blade.cancel_drag()
    assert not blade.dragging
    assert blade.release(300.0, 300.0) is None
    assert blade.cursor == (300.0, 300.0)


@given(pixels, turns)
def test_the_fixed_blade_crosses_the_whole_region_through_the_cursor(cursor, steps):
    blade = BladeInput(WIDTH, HEIGHT)
    for step in steps:
        blade.turn(step)
    blade.move(*cursor)
    start, end = blade.fixed_blade()
    assert np.mean([start, end], axis=0) == pytest.approx(cursor)
    along = direction(start, end)
    assert along == pytest.approx((math.cos(blade.angle), math.sin(blade.angle)))
    # a straight line through a point inside: ends outside mean it spans the region
    assert outside_region(start) and outside_region(end)


@given(turns)
@example([-1, 3, -2])  # back to 0 by way of -5.6e-17, which % pi rounded up to pi
def test_turning_goes_in_whole_steps_and_a_half_turn_is_the_same_blade(steps):
    blade = BladeInput(WIDTH, HEIGHT)
    for step in steps:
        blade.turn(step)
    assert 0.0 <= blade.angle < math.pi
    total = sum(steps) * TURN_STEP
    # Same line: the angle differs from the summed turns by whole half turns.
    half_turns = (total - blade.angle) / math.pi
    assert half_turns == pytest.approx(round(half_turns), abs=1e-9)


def test_turns_are_counter_clockwise_on_screen():
    blade = BladeInput(WIDTH, HEIGHT)
    blade.move(500.0, 500.0)
    steps = round(math.radians(90.0) / TURN_STEP)
    blade.turn(steps)
    start, end = blade.fixed_blade()
    assert direction(start, end) == pytest.approx((0.0, 1.0), abs=1e-12)
    blade.turn(-steps)
    assert blade.angle == pytest.approx(0.0)
    blade.turn(-1)
    assert blade.angle == pytest.approx(math.pi - TURN_STEP)
