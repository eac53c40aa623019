"""Driving the core's step generators (fracture, shatter) to their result, as a test or benchmark does."""

from __future__ import annotations


def run(steps):
    """Step `steps` to its end; returns the generator's return value."""
    while True:
        try:
            next(steps)
        except StopIteration as finished:
            return finished.value
