"""`blender -c blade_slice ARGS`: the installed extension's own command line (the same `cli.main`)."""

from __future__ import annotations

from typing import Any

import bpy

from .batch import CLI_COMMAND_ID
from .cli import main

_handle: Any = None  # what Blender returned when the command was registered (an opaque handle)


def execute(argv: list[str]) -> int:
    """Blender calls this with the arguments after `-c blade_slice`; the result is Blender's exit code."""
    return main(argv, prog=f"blender -c {CLI_COMMAND_ID}")


def register() -> None:
    global _handle
    _handle = bpy.utils.register_cli_command(CLI_COMMAND_ID, execute)


def unregister() -> None:
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
