"""`python -m blade_slice`: see pipeline/cli.py."""

# Before anything else: a signal from here on is recorded and ends the run with 130 or 143 (pipeline/interrupts.py).
from .pipeline import interrupts, stages

interrupts.install()
stages.reached("start")

import sys  # noqa: E402

from .pipeline.cli import interrupted_line, main  # noqa: E402

code = main()
stages.reached("exit")
code = interrupts.final_exit_code(code, interrupted_line())
if "bpy" in sys.modules:
    from .compat import leave_without_teardown

    leave_without_teardown(code)
sys.exit(code)
