"""The add-on's two kinds of error, in a module of their own so that every other module can import them."""

from __future__ import annotations


class SliceError(ValueError):
    """A cut that cannot be made; the message names the object and the reason."""


class CommandError(Exception):
    """A problem the user of the command line can fix; printed as one line."""
