"""Driving the core's step generators (fracture, shatter) to their result, as a test or benchmark does."""

from __future__ import annotations

from collections.abc import Generator
from typing import TypeVar

from blade_slice.ui.timed_steps import run_for

Result = TypeVar("Result")


def run(steps: Generator[object, None, Result]) -> Result | None:
    """Step `steps` to its end; returns the generator's return value."""
    return run_for(steps)[1]
