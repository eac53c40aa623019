"""Callbacks that scripts register to hear about every cut, like a game's on-sliced event.

    def on_slice(source_name, upper, lower, plane_co, plane_no): ...
    blade_slice.add_slice_listener(on_slice)

`upper` and `lower` are tuples of the new objects on each side of the plane:
one each, or one per connected part when a half falls apart.

A failing listener is logged, with its traceback, and does not undo the cut or stop the others.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from typing import Any

log = logging.getLogger(__name__)
Point = tuple[float, ...]
SliceListener = Callable[[str, tuple[Any, ...], tuple[Any, ...], Point, Point], None]

_listeners: list[SliceListener] = []


def add_slice_listener(listener: SliceListener) -> None:
    """Call `listener(source_name, upper, lower, plane_co, plane_no)` after each cut (world-space plane).

    `upper` and `lower` are tuples of the pieces on each side.
    """
    if not callable(listener):
        raise TypeError(f"a slice listener must be callable, got {listener!r}")
    if listener not in _listeners:
        _listeners.append(listener)


def remove_slice_listener(listener: SliceListener) -> None:
    if listener in _listeners:
        _listeners.remove(listener)


def clear_slice_listeners() -> None:
    _listeners.clear()


def notify_slice(
    source_name: str,
    upper: tuple[Any, ...],
    lower: tuple[Any, ...],
    plane_co: Sequence[float],
    plane_no: Sequence[float],
) -> None:
    """Tell every listener about a cut."""
    for listener in list(_listeners):
        try:
            listener(source_name, upper, lower, tuple(plane_co), tuple(plane_no))
        except Exception:  # a script's bug must not break the artist's cut
            log.exception(
                "slice listener %s failed after cutting %s", getattr(listener, "__name__", listener), source_name
            )
