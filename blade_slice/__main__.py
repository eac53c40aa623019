"""`python -m blade_slice`: see cli.py."""

import sys

from .cli import main

sys.exit(main())
