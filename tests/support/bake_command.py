"""The bake command line as a pipeline starts it, for tests and benchmarks that run it as a process."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # run from here, so that `-m blade_slice` is this checkout


def bake_command(*arguments) -> list[str]:
    """`python -m blade_slice bake ARGUMENTS...` with this interpreter; paths and numbers become strings."""
    return [sys.executable, "-m", "blade_slice", "bake", *map(str, arguments)]
