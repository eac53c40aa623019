"""The add-on's two kinds of error, in a module of their own so that every other module can import them."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


class SliceError(ValueError):
    """A cut that cannot be made; the message names the object and the reason."""


class CommandError(Exception):
    """A problem the user of the command line can fix; printed as one line."""


def named_error(name: str, error: ValueError, hint: str = "") -> SliceError:
    """`error` as a SliceError whose message names `name`, once (`hint` says how to repair it)."""
    message = str(error)
    return SliceError(message if message.startswith(f"{name}: ") else f"{name}: {message}{hint}")


@contextlib.contextmanager
def errors_named(name: str, hint: str = "") -> Iterator[None]:
    """ValueErrors inside come out as SliceErrors naming `name`: the one wrap every cutting tool uses."""
    try:
        yield
    except ValueError as error:
        raise named_error(name, error, hint) from None
