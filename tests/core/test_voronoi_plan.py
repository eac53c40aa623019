"""Shared cuts for Voronoi cells (`core.fracture.cells`): the polytopes that steer them, and cells that stay
exactly what clipping each from the whole mesh gives, even when the plan is wrong."""

from __future__ import annotations

import numpy as np
import pytest

from blade_slice.core.fracture import points
from blade_slice.core.fracture.cells import Plan, Split, cell_polytopes
from blade_slice.core.fracture.voronoi import _Cells, flagged, voronoi_steps
from blade_slice.core.mesh.mass import volume_and_center
from blade_slice.core.slice.slicer import slice_mesh
from tests.support import primitives
from tests.support.reference_models import reference_model
from tests.support.steps import run


def built_cells(mesh, seeds, plan=None, margin=0.0) -> dict:
    """seed -> (volume, faces) of its cell, built by `plan` (the polytopes' plan when None)."""
    cells = _Cells(flagged(mesh), seeds, margin, 0, {})
    walked = cells.walk(cells.plan() if plan is None else plan, cells.mesh, [])
    return {i: (volume_and_center(cell)[0], cell.num_faces) for i, cell, _ in walked if cell is not None}


def test_polytopes_hold_their_seeds_region_and_nothing_nearer_another_seed():
    rng = np.random.default_rng(4)
    seeds = rng.uniform(-1, 1, (40, 3))
    low, high = np.full(3, -1.0), np.full(3, 1.0)
    polytopes = cell_polytopes(seeds, low, high, 0.0)
    for i, polytope in enumerate(polytopes):
        distances = np.linalg.norm(polytope.vertices[:, None, :] - seeds[None, :, :], axis=2)
        assert (distances[:, i] <= distances.min(axis=1) + 1e-9).all()
        for j in polytope.neighbours:
            assert i in polytopes[j].neighbours  # a shared face belongs to both
    probes = rng.uniform(-1, 1, (500, 3))
    owner = np.linalg.norm(probes[:, None, :] - seeds[None, :, :], axis=2).argmin(axis=1)
    directions = rng.normal(size=(64, 3))
    for probe, i in zip(probes, owner):  # inside the convex hull: no direction sees it beyond every vertex
        assert ((polytopes[i].vertices @ directions.T).max(axis=0) >= directions @ probe - 1e-9).all()


@pytest.mark.parametrize("name", ["fandisk", "cow"])
def test_shared_cuts_give_the_cells_of_clipping_each_from_the_whole_mesh(name):
    mesh = reference_model(name)
    seeds = points.random_in_volume(mesh, 24, np.random.default_rng(3))
    shared = built_cells(mesh, seeds)
    alone = built_cells(mesh, seeds, Plan(list(range(len(seeds)))))
    assert shared.keys() == alone.keys()
    for i, (volume, faces) in alone.items():
        assert shared[i][0] == pytest.approx(volume, rel=1e-9)
        assert shared[i][1] == faces


def test_a_wrong_plan_still_gives_exact_cells():
    """A split that claims every cell lies on one side: the cells it cuts are found and clipped again."""
    mesh = primitives.uv_sphere(32, 16)
    seeds = points.random_in_volume(mesh, 10, np.random.default_rng(5))
    wrong = Plan([], Split(0, 1, Plan([0] + list(range(2, 10))), Plan([1])))
    alone = built_cells(mesh, seeds, Plan(list(range(10))))
    for margin in (0.0, 0.02):
        misled = built_cells(mesh, seeds, wrong, margin)
        truth = alone if margin == 0.0 else built_cells(mesh, seeds, Plan(list(range(10))), margin)
        assert misled.keys() == truth.keys()
        for i, (volume, faces) in truth.items():
            assert misled[i] == (pytest.approx(volume, rel=1e-9), faces)


def test_most_cells_are_clipped_from_a_piece_smaller_than_the_mesh():
    mesh = primitives.uv_sphere(48, 24, triangulate=True)
    seeds = points.random_in_volume(mesh, 32, np.random.default_rng(6))
    result = run(voronoi_steps(mesh, seeds))
    assert len(result.pieces) == 32
    assert sum(result.cut_sizes) < 0.5 * len(seeds) * mesh.num_faces


def test_the_bounding_planes_cut_from_the_whole_mesh_give_each_cell():
    """What the benchmark's reference builds each cell from."""
    mesh = primitives.uv_sphere(32, 16)
    seeds = points.random_in_volume(mesh, 12, np.random.default_rng(7))
    result = run(voronoi_steps(mesh, seeds, separate_parts=False))
    for piece, seed in zip(result.pieces, result.cells):
        cell = mesh
        planes = result.cell_planes[seed]
        reaches = [abs(float((seeds[seed] - point) @ normal)) for point, normal in planes]
        assert reaches == sorted(reaches)  # nearest the seed first
        for point, normal in planes:
            cell = slice_mesh(cell, point, normal, keep="UPPER").upper
        assert volume_and_center(cell)[0] == pytest.approx(piece.volume, rel=1e-9)


def test_seeds_closer_than_the_spacing_are_one_seed_and_leave_the_other_cells_alone():
    mesh = primitives.uv_sphere(32, 16)
    whole = volume_and_center(mesh)[0]
    twins = built_cells(mesh, np.array([[0.1, 0.2, 0.0], [0.1, 0.2, 1e-13]]))
    assert [volume for volume, _ in twins.values()] == [pytest.approx(whole, rel=1e-9)] * 2  # not halves
    seeds = points.random_in_volume(mesh, 8, np.random.default_rng(8))
    alone, with_twin = built_cells(mesh, seeds), built_cells(mesh, np.concatenate([seeds, seeds[:1] + 1e-13]))
    assert with_twin[8] == (pytest.approx(with_twin[0][0], rel=1e-9), with_twin[0][1])
    for i, (volume, faces) in alone.items():
        assert with_twin[i] == (pytest.approx(volume, rel=1e-9), faces)
