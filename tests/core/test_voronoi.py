"""Voronoi cells and the fracture around them (`core.fracture`), without Blender.

Cells of a closed mesh must be closed, valid, add up to the mesh's volume,
hold only points nearer their own seed than any other, come out the same for
the same seed, and number exactly the seeds when the source is convex. The
touching pairs are checked against an independent judge: cells that share a
position (a cap's corner) and nothing else.
"""

from __future__ import annotations

import numpy as np
import pytest
from mesh_checks import edges_match_faces, is_closed_manifold

from blade_slice.core.fracture import points
from blade_slice.core.fracture.fracture import FractureOptions, FractureResult, fracture_steps
from blade_slice.core.fracture.planes import ShatterOptions
from blade_slice.core.fracture.voronoi import voronoi_steps
from blade_slice.core.mesh.mass import volume_and_center
from blade_slice.core.mesh.mesh_data import MeshData
from tests.support import primitives
from tests.support.reference_models import REFERENCE_MODELS, reference_model
from tests.support.steps import run

VOLUME_RELATIVE = 1e-6
CAP_MATERIAL = 2


def fracture(mesh: MeshData, pieces: int, seed: int = 0, **options) -> FractureResult:
    settings = ShatterOptions(pieces=pieces, seed=seed)
    return run(fracture_steps(mesh, settings, FractureOptions(pattern="VORONOI", **options)))


def volume(mesh: MeshData) -> float:
    return volume_and_center(mesh)[0]


def size(mesh: MeshData) -> float:
    return float(np.linalg.norm(np.ptp(mesh.positions, axis=0)))


def min_distance(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2).min()))


# -- the cells -------------------------------------------------------------------


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_cells_of_a_closed_model_are_closed_valid_and_add_up(name):
    mesh = reference_model(name)
    result = fracture(mesh, 16, seed=5)
    assert len(result.pieces) >= 16
    total = 0.0
    for piece in result.pieces:
        piece.mesh.validate()
        assert edges_match_faces(piece.mesh)
        assert is_closed_manifold(piece.mesh)
        assert len(piece.cap_faces) > 0
        piece_volume = volume(piece.mesh)
        assert piece_volume > 0
        total += piece_volume
    assert total == pytest.approx(volume(mesh), rel=VOLUME_RELATIVE)


@pytest.mark.parametrize("name", ["fandisk", "sphere"])
def test_the_count_is_met_exactly(name):
    """Seeds inside a mesh each have a cell; fandisk and a sphere hold every cell in one part."""
    mesh = reference_model(name) if name != "sphere" else primitives.uv_sphere(48, 24)
    for count in (2, 7, 33):
        result = fracture(mesh, count, seed=count)
        assert len(result.seeds) == count
        assert len(result.pieces) == count


@pytest.mark.parametrize("name", ["spot", "cow"])
def test_every_point_of_a_cell_is_nearest_its_own_seed(name):
    mesh = reference_model(name)
    seeds = points.random_in_volume(mesh, 12, np.random.default_rng(2))
    result = run(voronoi_steps(mesh, seeds))
    tolerance = 1e-6 * size(mesh)
    assert sorted(set(result.cells)) == list(range(12))
    for piece, cell in zip(result.pieces, result.cells):
        distances = np.linalg.norm(piece.mesh.positions[:, None, :] - seeds[None, :, :], axis=2)
        own = distances[:, cell]
        assert (own <= distances.min(axis=1) + tolerance).all()


def test_the_same_seed_gives_the_same_cells():
    mesh = reference_model("spot")
    first, again, other = (fracture(mesh, 10, seed=s, noise=0.05) for s in (4, 4, 5))
    assert len(first.pieces) == len(again.pieces)
    for a, b in zip(first.pieces, again.pieces):
        np.testing.assert_array_equal(a.mesh.positions, b.mesh.positions)
        np.testing.assert_array_equal(a.mesh.corner_verts, b.mesh.corner_verts)
    assert not np.array_equal(first.seeds, other.seeds)


def test_cap_faces_get_the_cap_material_and_attributes_are_carried():
    mesh = primitives.uv_sphere(32, 16)
    mesh.add_attribute("heat", "POINT", mesh.positions[:, 0].astype(np.float32), "FLOAT")
    result = run(
        fracture_steps(
            mesh,
            ShatterOptions(pieces=6, seed=1),
            FractureOptions(pattern="VORONOI"),
            cap_material_index=CAP_MATERIAL,
        )
    )
    for piece in result.pieces:
        assert set(piece.mesh.attributes) == set(mesh.attributes) | {"material_index"}  # the caps' own
        materials = piece.mesh.attributes["material_index"].data
        assert (materials[piece.cap_faces] == CAP_MATERIAL).all()
        # a float on points is interpolated along cut edges: still the x coordinate
        np.testing.assert_allclose(piece.mesh.attributes["heat"].data, piece.mesh.positions[:, 0], atol=1e-5)


# -- margin ------------------------------------------------------------------------


def test_a_margin_leaves_that_gap_between_cells():
    mesh = primitives.uv_sphere(32, 16)
    margin = 0.05
    result = fracture(mesh, 8, seed=3, margin=margin)
    assert len(result.pieces) == 8
    for i, a in enumerate(result.pieces):
        assert is_closed_manifold(a.mesh)
        for b in result.pieces[i + 1 :]:
            assert min_distance(a.mesh.positions, b.mesh.positions) >= margin * (1 - 1e-6)
    assert sum(volume(p.mesh) for p in result.pieces) < volume(mesh)


# -- which pieces touch -----------------------------------------------------------------


@pytest.mark.parametrize("name", ["fandisk", "spot"])
def test_contacts_are_exactly_the_pairs_that_share_a_cap(name):
    mesh = reference_model(name)
    result = fracture(mesh, 12, seed=8)
    tolerance = 1e-7 * size(mesh)
    judged = [
        (i, j)
        for i, a in enumerate(result.pieces)
        for j, b in enumerate(result.pieces)
        if i < j and min_distance(a.mesh.positions, b.mesh.positions) <= tolerance
    ]
    assert result.contacts == judged
    assert len(judged) >= len(result.pieces) - 1  # the cells of one connected model hang together


def test_contacts_with_a_margin_are_the_pairs_without_it():
    mesh = primitives.uv_sphere(32, 16)
    assert fracture(mesh, 9, seed=6, margin=0.02).contacts == fracture(mesh, 9, seed=6).contacts


def on_surface_of_convex(points: np.ndarray, mesh: MeshData, tolerance: float) -> np.ndarray:
    """Whether each point lies within `tolerance` of the convex closed `mesh` (inside it or on it)."""
    offsets = mesh.face_offsets
    worst = np.full(len(points), -np.inf)
    for f in range(mesh.num_faces):
        corners = mesh.positions[mesh.corner_verts[offsets[f] : offsets[f + 1]]].astype(np.float64)
        normal = np.cross(corners, np.roll(corners, -1, axis=0)).sum(axis=0)  # Newell's: any polygon
        normal /= np.linalg.norm(normal)
        worst = np.maximum(worst, (points - corners[0]) @ normal)
    return worst <= tolerance


def cap_samples(piece, rng, per_face: int = 2000) -> np.ndarray:
    """Random points on the cap faces of a convex piece (its cap faces are convex: fans cover them)."""
    found = []
    offsets = piece.mesh.face_offsets
    for f in piece.cap_faces:
        corners = piece.mesh.positions[piece.mesh.corner_verts[offsets[f] : offsets[f + 1]]].astype(np.float64)
        for k in range(1, len(corners) - 1):
            u, v = rng.random((2, per_face))
            flip = u + v > 1
            u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
            found.append(
                corners[0] + u[:, None] * (corners[k] - corners[0]) + v[:, None] * (corners[k + 1] - corners[0])
            )
    return np.concatenate(found)


@pytest.mark.parametrize("seed", [2, 3])
def test_planes_pattern_finds_contacts_too(seed):
    """The pieces of a cube are convex: two touch over an area when points on one's caps lie on the other."""
    mesh = primitives.cube()
    result = run(fracture_steps(mesh, ShatterOptions(pieces=6, seed=seed), FractureOptions(pattern="PLANES")))
    assert len(result.pieces) == 6
    rng = np.random.default_rng(0)
    samples = [cap_samples(piece, rng) for piece in result.pieces]
    judged = [
        (i, j)
        for i in range(len(result.pieces))
        for j in range(i + 1, len(result.pieces))
        if on_surface_of_convex(samples[i], result.pieces[j].mesh, 1e-9).any()
    ]
    assert result.contacts == judged


# -- recursion ------------------------------------------------------------------------


def test_recursion_splits_every_piece_again_and_keeps_the_volume():
    mesh = primitives.uv_sphere(32, 16)
    result = fracture(mesh, 4, seed=2, recursion=1, recursion_pieces=3)
    assert len(result.pieces) == 12
    assert sum(volume(p.mesh) for p in result.pieces) == pytest.approx(volume(mesh), rel=VOLUME_RELATIVE)
    for piece in result.pieces:
        assert is_closed_manifold(piece.mesh)


def test_recursion_limit_order_and_chance():
    mesh = primitives.uv_sphere(32, 16)
    base = fracture(mesh, 6, seed=9)
    volumes = sorted(abs(p.volume) for p in base.pieces)
    big = fracture(mesh, 6, seed=9, recursion=1, recursion_limit=1, recursion_order="BIG", recursion_pieces=2)
    assert len(big.pieces) == 7
    # the largest cell was split: the largest piece left is the second largest of the base
    assert max(abs(p.volume) for p in big.pieces) == pytest.approx(volumes[-2], rel=1e-9)
    small = fracture(mesh, 6, seed=9, recursion=1, recursion_limit=1, recursion_order="SMALL", recursion_pieces=2)
    assert min(abs(p.volume) for p in small.pieces) < volumes[0]
    assert len(fracture(mesh, 6, seed=9, recursion=2, recursion_chance=0.0).pieces) == 6


def test_recursion_near_the_cursor_splits_the_nearest_piece():
    mesh = primitives.uv_sphere(32, 16)
    cursor = (0.6, 0.0, 0.0)
    base = fracture(mesh, 6, seed=9)
    nearest = min(base.pieces, key=lambda p: np.linalg.norm(p.center - cursor))
    result = fracture(
        mesh, 6, seed=9, recursion=1, recursion_limit=1, recursion_order="CURSOR", cursor=cursor, recursion_pieces=2
    )
    assert len(result.pieces) == 7
    assert not any(np.allclose(p.center, nearest.center) for p in result.pieces)


# -- point sources --------------------------------------------------------------------


def test_random_points_lie_inside_the_volume():
    mesh = reference_model("cow")
    found = points.random_in_volume(mesh, 200, np.random.default_rng(0))
    assert found.shape == (200, 3)
    assert points.inside(mesh, found).all()
    sphere = primitives.uv_sphere(64, 32)
    inside_sphere = points.random_in_volume(sphere, 300, np.random.default_rng(1))
    assert (np.linalg.norm(inside_sphere, axis=1) < 1.0).all()
    grid = np.random.default_rng(2).uniform(-1.2, 1.2, size=(2000, 3))
    radius = np.linalg.norm(grid, axis=1)
    clear = np.abs(radius - 1.0) > 0.01  # the faceted sphere lies within 0.005 of the round one
    np.testing.assert_array_equal(points.inside(sphere, grid)[clear], radius[clear] < 1.0)


def test_cursor_points_concentrate_near_the_cursor():
    mesh = primitives.uv_sphere(32, 16)
    near = points.near_point(mesh, (0.5, 0.0, 0.0), 100, 0.1, np.random.default_rng(0))
    assert points.inside(mesh, near).all()
    assert np.median(np.linalg.norm(near - (0.5, 0.0, 0.0), axis=1)) < 0.25
    result = fracture(mesh, 20, seed=1, source="CURSOR", cursor=(0.5, 0.0, 0.0), cursor_radius=0.1)
    assert len(result.pieces) == 20
    smallest = min(result.pieces, key=lambda p: p.volume)
    assert np.linalg.norm(smallest.center - (0.5, 0.0, 0.0)) < 0.5


def test_vertex_source_and_too_few_points():
    mesh = primitives.cube()  # 8 corners: asked for 20 cells, it gives 8
    result = fracture(mesh, 20, seed=1, source="VERTS", noise=0.01)
    assert len(result.seeds) == 8
    assert len(result.pieces) == 8
    assert sum(volume(p.mesh) for p in result.pieces) == pytest.approx(8.0, rel=VOLUME_RELATIVE)


def test_given_points_and_their_errors():
    mesh = primitives.cube()
    given = np.array([[-0.5, 0, 0], [0.5, 0, 0], [0.5, 0, 0]])  # a repeated point counts once
    settings = ShatterOptions(pieces=3)
    result = run(fracture_steps(mesh, settings, FractureOptions("VORONOI", "PARTICLES"), source_points=given))
    assert len(result.pieces) == 2
    assert [round(p.volume, 9) for p in result.pieces] == [4.0, 4.0]
    with pytest.raises(ValueError, match="no particles"):
        fracture_steps(mesh, settings, FractureOptions("VORONOI", "PARTICLES"), source_points=np.zeros((0, 3)))
    with pytest.raises(ValueError, match="pattern must be one of"):
        fracture_steps(mesh, settings, FractureOptions("HEXAGONS"))
    with pytest.raises(ValueError, match="margin"):
        fracture_steps(mesh, settings, FractureOptions("VORONOI", margin=-1.0))
    with pytest.raises(ValueError, match="cursor"):
        fracture_steps(mesh, settings, FractureOptions("VORONOI", "CURSOR"))


# -- the one-sided cut the cells use --------------------------------------------------------


@pytest.mark.parametrize("name", ["cow", "fandisk"])
def test_a_cut_keeping_the_upper_half_builds_the_same_upper_half(name):
    from blade_slice.core.slice.slicer import slice_mesh

    mesh = reference_model(name)
    point, normal = mesh.positions.mean(axis=0), np.array([0.3, -0.5, 0.8])
    both = slice_mesh(mesh, point, normal, cap_material_index=CAP_MATERIAL)
    upper = slice_mesh(mesh, point, normal, cap_material_index=CAP_MATERIAL, keep="UPPER")
    assert not upper.missed and not upper.lower_built and upper.lower.is_empty()
    for field in ("positions", "corner_verts", "face_offsets", "edges", "corner_edges"):
        np.testing.assert_array_equal(getattr(upper.upper, field), getattr(both.upper, field))
    np.testing.assert_array_equal(upper.upper_cap_faces, both.upper_cap_faces)
    np.testing.assert_array_equal(upper.upper_cap_edges, both.upper_cap_edges)
    top, bottom = mesh.positions[:, 2].max() + 1.0, mesh.positions[:, 2].min() - 1.0
    assert slice_mesh(mesh, (0, 0, top), (0, 0, 1), keep="UPPER").missed  # wholly below: the upper half is empty
    above = slice_mesh(mesh, (0, 0, bottom), (0, 0, 1), keep="UPPER")
    assert above.missed and above.upper is mesh
    with pytest.raises(ValueError, match="keep must be one of"):
        slice_mesh(mesh, point, normal, keep="LOWER")
