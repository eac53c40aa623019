"""Each half's volume and centre of mass from the cut (`SliceResult.volume_and_center`) are those
`core.mesh.mass.volume_and_center` measures on the half, to 1e-9 relative, for closed inputs of every
kind: triangle and quad meshes, n-gons, non-planar faces, reference models, vertices on the plane,
float32, far from unit size; and a miss and a one-sided cut give what their halves do."""

from __future__ import annotations

import numpy as np
import pytest
from mesh_checks import is_closed_manifold
from strategies import triangulated

from blade_slice.core.mesh.mass import volume_and_center
from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.primitives import cube, cylinder, torus, uv_sphere
from tests.support.reference_models import REFERENCE_MODELS, reference_model

NORMALS = [(0.31, -0.22, 0.92), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (-0.7, 0.5, 0.1)]


def jittered(mesh: MeshData, share: float = 0.1) -> MeshData:
    """`mesh` with each vertex moved by up to `share` of its shortest edge: its quads are no longer planar."""
    edges = mesh.positions[mesh.edges]
    shortest = float(np.linalg.norm(edges[:, 0] - edges[:, 1], axis=1).min())
    jitter = np.random.default_rng(0).uniform(-share, share, mesh.positions.shape) * shortest
    return MeshData(mesh.positions + jitter, mesh.corner_verts, mesh.face_offsets)


def assert_cut_figures_are_the_halves(mesh: MeshData, point, normal, **options) -> None:
    result = slice_mesh(mesh, point, normal, **options)
    size = float(np.ptp(mesh.positions, axis=0).max())
    for side, half in ((1, result.upper), (-1, result.lower)):
        volume, center = result.volume_and_center(side)
        expected_volume, expected_center = volume_and_center(half)
        assert volume == pytest.approx(expected_volume, rel=1e-9, abs=1e-12 * size**3)
        np.testing.assert_allclose(center, expected_center, rtol=0, atol=1e-9 * size)


MESHES = {
    "triangle sphere": lambda: uv_sphere(32, 16, triangulate=True),
    "quad sphere": lambda: uv_sphere(24, 12),
    "torus": lambda: torus(24, 8),
    "triangulated torus": lambda: triangulated(torus(6, 5, 1.0, 0.5)),
    "cylinder (n-gon caps)": lambda: cylinder(12),
    "cube": cube,
    "jittered quad sphere (non-planar quads)": lambda: jittered(uv_sphere(24, 12)),
    "jittered torus": lambda: jittered(torus(24, 8), 0.2),
}


@pytest.mark.parametrize("name", MESHES)
@pytest.mark.parametrize("normal", NORMALS)
def test_the_cut_gives_each_closed_half_its_volume_and_center(name, normal):
    mesh = MESHES[name]()
    assert is_closed_manifold(mesh)
    assert_cut_figures_are_the_halves(mesh, (0.013, -0.021, 0.037), normal)


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_the_cut_gives_each_half_of_a_reference_model_its_volume_and_center(name):
    mesh = reference_model(name)
    rng = np.random.default_rng(3)
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    for _ in range(5):
        assert_cut_figures_are_the_halves(mesh, lo + rng.random(3) * (hi - lo), rng.normal(size=3))


def test_planes_through_vertices_and_along_faces_give_the_halves_figures():
    sphere = uv_sphere(16, 8)
    assert_cut_figures_are_the_halves(sphere, sphere.positions[5], (0.0, 0.0, 1.0))  # a ring of vertices
    assert_cut_figures_are_the_halves(cube(), (0.0, 0.0, 0.0), (1.0, 1.0, 0.0))  # through two edges
    mesh = triangulated(torus(6, 5, 1.0, 0.5))  # along an edge both of whose faces are on one side
    a, b = mesh.positions[16], mesh.positions[17]
    assert_cut_figures_are_the_halves(mesh, a, np.cross(b - a, (0.0, 1.0, 0.0)))


@pytest.mark.parametrize("scale", [2.0**-120, 1e-30, 1.0, 1e30, 2.0**110])
def test_the_figures_hold_far_from_unit_size_and_far_from_the_origin(scale):
    sphere = uv_sphere(24, 12, triangulate=True)
    mesh = MeshData(sphere.positions * scale + 3.0 * scale, sphere.corner_verts, sphere.face_offsets)
    assert_cut_figures_are_the_halves(mesh, np.array([0.1, 0.2, -0.1]) * scale + 3.0 * scale, (0.3, 0.1, 1.0))


def test_float32_halves_are_weighed_as_stored():
    sphere = uv_sphere(24, 12, triangulate=True)
    mesh = MeshData(sphere.positions.astype(np.float32), sphere.corner_verts, sphere.face_offsets)
    assert_cut_figures_are_the_halves(mesh, (0.01, 0.02, 0.03), (0.3, 0.1, 1.0))


def test_a_miss_an_upper_only_cut_and_uncapped_halves():
    sphere = uv_sphere(16, 8)
    result = slice_mesh(sphere, (0.0, 0.0, 5.0), (0.0, 0.0, 1.0))
    assert result.missed
    assert result.volume_and_center(-1)[0] == pytest.approx(volume_and_center(sphere)[0], rel=1e-12)
    assert result.volume_and_center(1)[0] == 0.0
    one_sided = slice_mesh(sphere, (0.0, 0.0, 0.2), (0.0, 0.0, 1.0), keep="UPPER")
    assert one_sided.volume_and_center(-1)[0] == 0.0
    assert one_sided.volume_and_center(1)[0] == pytest.approx(volume_and_center(one_sided.upper)[0], rel=1e-9)
    # Uncapped halves are open; their signed volumes share one apex, so they still add up to the mesh's.
    uncapped = slice_mesh(sphere, (0.0, 0.0, 0.2), (0.0, 0.3, 1.0), cap=False)
    total = uncapped.volume_and_center(1)[0] + uncapped.volume_and_center(-1)[0]
    assert total == pytest.approx(volume_and_center(sphere)[0], rel=1e-12)
    with pytest.raises(ValueError, match="side"):
        result.volume_and_center(0)


def test_the_figures_are_the_cuts_signed_volumes_which_add_up_to_the_meshs():
    mesh = torus(24, 8)
    result = slice_mesh(mesh, (0.1, 0.0, 0.0), (1.0, 0.2, 0.1))
    (upper, upper_center), (lower, lower_center) = result.volume_and_center(1), result.volume_and_center(-1)
    volume, center = volume_and_center(mesh)
    assert upper > 0 and lower > 0
    assert upper + lower == pytest.approx(volume, rel=1e-12)
    np.testing.assert_allclose((upper * upper_center + lower * lower_center) / volume, center, atol=1e-12)
