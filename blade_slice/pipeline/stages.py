"""The named stages of a bake, and a hook that stops the bake at one of them.

`BLADE_SLICE_STOP_AT=STAGE[:SIGNAL]` makes the process that reaches STAGE send
itself SIGNAL (INT, TERM, KILL, STOP...; INT if not given), the first time only.
Tests interrupt, kill and pause bakes this way at exact points instead of at
moments on a clock.
"""

from __future__ import annotations

import os
import signal

STOP_ENV = "BLADE_SLICE_STOP_AT"
# In the order a bake meets them. "batch-*" are the batch parent's; its workers meet the others.
STAGES = (
    "start",  # the first line of `python -m blade_slice`
    "parsed",  # the command line is read
    "starting-blender",  # just before `import bpy` and the add-on's registration
    "blender-started",
    "loading",  # the output is claimed, the input about to be read
    "loaded",
    "cutting",  # every cut (the first one stops it)
    "saving",  # the pieces are made; the temporary file is about to be written
    "saved",  # the temporary file is complete, not yet renamed
    "renamed",  # the output is in place
    "exit",
    "batch-launched",  # a worker was started
    "batch-collected",  # a worker's result was read
    "batch-report",  # the report is about to be written
)


_fired = False


def reached(stage: str) -> None:
    """Called by the bake at `stage`; sends the signal `STOP_ENV` asks for when it names this stage."""
    global _fired
    assert stage in STAGES, stage
    wanted = os.environ.get(STOP_ENV)
    if not wanted or _fired:
        return
    name, _, signal_name = wanted.partition(":")
    if name == stage:
        _fired = True
        os.kill(os.getpid(), signal.Signals[f"SIG{signal_name or 'INT'}"])
