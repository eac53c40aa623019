"""Random cuts and shatters of three reference models (tests/data/models): every half and piece of these
closed, welded meshes is closed and consistently oriented, and the signed volumes add up.

CI runs a sample; BLADE_SLICE_HYPOTHESIS=thorough runs the full counts (6,000 random cuts of cow, 64 seeds
of 64 pieces on each model).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from mesh_checks import is_closed_manifold, signed_volume

from blade_slice.core.fracture.planes import shatter_mesh
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.reference_models import REFERENCE_MODELS, reference_model

THOROUGH = os.environ.get("BLADE_SLICE_HYPOTHESIS") == "thorough"
CUTS = {"cow": 6000, "spot": 2000, "fandisk": 2000} if THOROUGH else {"cow": 150, "spot": 60, "fandisk": 60}
SHATTER_SEEDS = range(64) if THOROUGH else (0, 62)  # cow seed 62 once left 3 pieces open
PIECES = 64


def _random_planes(mesh, count: int, seed: int):
    rng = np.random.default_rng(seed)
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    for _ in range(count):
        yield lo + rng.random(3) * (hi - lo), rng.normal(size=3)


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_random_cuts_leave_closed_halves_whose_volumes_add_up(name):
    mesh = reference_model(name)
    assert is_closed_manifold(mesh)
    volume = signed_volume(mesh)
    open_halves, worst, cut = 0, 0.0, 0
    for point, normal in _random_planes(mesh, CUTS[name], seed=0):
        result = slice_mesh(mesh, point, normal)
        if result.missed:
            continue
        cut += 1
        open_halves += (not is_closed_manifold(result.upper)) + (not is_closed_manifold(result.lower))
        worst = max(worst, abs(signed_volume(result.upper) + signed_volume(result.lower) - volume) / volume)
        assert result.open_chains == 0
    assert cut > CUTS[name] // 2
    assert open_halves == 0
    assert worst < 1e-9


@pytest.mark.parametrize(
    "name, point, normal",
    [
        ("cow", (-3.655, 0.0, 0.0), (1.0, 0.0, 0.0)),  # once flipped the head's cap
        # Through a tiny loop (1e-5 across) round a vertex just off the plane, which once welded to nothing.
        (
            "cow",
            (3.5929270959162, -2.146160892756248, -0.8013285960218367),
            (1.0688862977193612, -0.3012127515519969, -1.4435668731131677),
        ),
    ],
)
def test_cuts_that_once_left_a_cow_open_are_closed(name, point, normal):
    mesh = reference_model(name)
    result = slice_mesh(mesh, point, normal)
    assert not result.missed
    assert is_closed_manifold(result.upper) and is_closed_manifold(result.lower)
    assert signed_volume(result.upper) + signed_volume(result.lower) == pytest.approx(signed_volume(mesh), rel=1e-9)


@pytest.mark.parametrize("seed", SHATTER_SEEDS)
@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_every_shatter_piece_is_closed(name, seed):
    mesh = reference_model(name)
    pieces = shatter_mesh(mesh, PIECES, seed=seed, jitter=0.3).pieces
    assert len(pieces) == PIECES
    assert [i for i, piece in enumerate(pieces) if not is_closed_manifold(piece.mesh)] == []
    # Not 1e-9 as for one cut: a cap through vertices snapped to the plane is flat only to the tolerance (1e-6),
    # and cut again its volume is counted by another fan (cow seed 38: 4.6e-9, docs/caps.md).
    assert sum(signed_volume(piece.mesh) for piece in pieces) == pytest.approx(signed_volume(mesh), rel=1e-7)
