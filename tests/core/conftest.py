"""Hypothesis profiles for the core's property-based tests.

"fast" (the default, what CI runs) keeps the suite quick and draws the same
examples every run, so a run that passed passes again; "thorough" runs ten times
as many examples, new ones each time: BLADE_SLICE_HYPOTHESIS=thorough python3.11 dev.py test.
"""

import os

from hypothesis import HealthCheck, settings

_SHARED = {
    "deadline": None,  # a cut's time depends on the mesh drawn and on the machine's load
    "database": None,  # no .hypothesis folder in the working tree
    "print_blob": True,  # a failure prints how to reproduce it
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
}
settings.register_profile("fast", max_examples=100, derandomize=True, **_SHARED)
settings.register_profile("thorough", max_examples=1000, **_SHARED)
settings.load_profile(os.environ.get("BLADE_SLICE_HYPOTHESIS", "fast"))
