"""`python -m blade_slice`: see cli.py."""

import os
import sys

from .pipeline.cli import main

code = main()
# The work is done and its files are in place: skip the interpreter's teardown, in which bpy 4.2
# can crash (after an interrupted exporter, say), turning the exit code into a SIGSEGV.
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)
