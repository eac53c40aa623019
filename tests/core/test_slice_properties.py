"""Property-based runs: random solids (perturbed primitives under random affine maps) cut
by random planes, many of them snapped through vertices, edges and faces, must keep
every invariant of a cut; with random faces taken away, they must still cut cleanly;
far from unit size, they must give the unit-size cut, scaled exactly. How many
examples each runs is the Hypothesis profile's (tests/core/conftest.py)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mesh_checks import is_closed_manifold, signed_volume, slice_problems
from strategies import cuts, scales

from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.transforms import unit_exponent
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.meshes import affine_test_field
from tests.support.primitives import cube, uv_sphere

TOLERANCE = 1e-6  # slice_mesh's default, as a fraction of the mesh size


@given(cuts())
def test_random_cuts_keep_every_invariant(cut):
    mesh, point, normal = cut
    result = slice_mesh(mesh, point, normal)
    assert slice_problems(mesh, result, point, normal, tolerance=TOLERANCE) == []
    for half in (result.upper, result.lower):
        np.testing.assert_allclose(
            half.attributes["test_point_float"].data,
            affine_test_field("test_point_float", half.positions),
            rtol=1e-5,
            atol=1e-4,
        )
    # faces wholly on one side are kept, each once, with their corner count
    unit = normal / np.linalg.norm(normal)
    size = np.ptp(mesh.positions, axis=0).max()
    distance = mesh.positions @ unit - point @ unit
    side = np.where(np.abs(distance) <= TOLERANCE * size, 0, np.sign(distance))
    corner_side = side[mesh.corner_verts]
    starts = mesh.face_offsets[:-1]
    highest, lowest = np.maximum.reduceat(corner_side, starts), np.minimum.reduceat(corner_side, starts)
    for sign, half, caps in ((1, result.upper, result.upper_cap_faces), (-1, result.lower, result.lower_cap_faces)):
        strictly = np.flatnonzero((highest == sign) & (lowest == sign))
        side_faces = np.setdiff1d(np.arange(half.num_faces), caps)
        source = half.attributes["source_face"].data[side_faces]
        order = np.argsort(source, kind="stable")
        found = np.searchsorted(source[order], strictly)
        assert np.all(source[order][np.minimum(found, len(source) - 1)] == strictly)
        assert np.all(np.bincount(source, minlength=mesh.num_faces)[strictly] == 1)
        np.testing.assert_array_equal(half.face_sizes[side_faces[order[found]]], mesh.face_sizes[strictly])


@given(cuts(), st.floats(0.0, 0.6), st.integers(0, 2**32 - 1))
def test_random_cuts_of_open_meshes_never_fail(cut, share_removed, seed):
    mesh, point, normal = cut
    keep = np.random.default_rng(seed).random(mesh.num_faces) >= share_removed
    opened = MeshData.from_pydata(mesh.positions, [f for f, k in zip(mesh.faces(), keep) if k])
    result = slice_mesh(opened, point, normal)
    assert slice_problems(opened, result, point, normal, closed=False, tolerance=TOLERANCE) == []
    if result.crossings:
        assert result.cap_loops + result.open_chains > 0


# -- far from unit size --------------------------------------------------------------------


def scaled_by(mesh: MeshData, scale: float, exponent: int = 0) -> MeshData:
    """`mesh` with positions times `scale`, then times 2**exponent (exact), its attributes shared."""
    return MeshData(
        np.ldexp(mesh.positions * scale, exponent),
        mesh.corner_verts,
        mesh.face_offsets,
        mesh.edges,
        mesh.corner_edges,
        mesh.attributes,
    )


def assert_same_halves(result, expected, exponent: int) -> None:
    """`result`'s halves are `expected`'s with positions times 2**exponent, to the bit."""
    for name in ("upper", "lower"):
        half, other = getattr(result, name), getattr(expected, name)
        np.testing.assert_array_equal(np.ldexp(other.positions, exponent), half.positions)
        for array in ("corner_verts", "face_offsets", "edges", "corner_edges"):
            np.testing.assert_array_equal(getattr(half, array), getattr(other, array))
        assert set(half.attributes) == set(other.attributes)
        for key, attr in half.attributes.items():
            np.testing.assert_array_equal(attr.data, other.attributes[key].data)
    for name in ("upper_cap_faces", "lower_cap_faces", "upper_cap_edges", "lower_cap_edges"):
        np.testing.assert_array_equal(getattr(result, name), getattr(expected, name))
    assert (result.crossings, result.cap_loops, result.open_chains) == (
        expected.crossings,
        expected.cap_loops,
        expected.open_chains,
    )


# A mesh 1e200 units across has world-space UVs beyond float32, as in Blender: inf, and a warning.
@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")
@given(cuts(), scales(), st.sampled_from(["BOUNDS", "WORLD"]))
def test_cuts_far_from_unit_size_are_the_unit_size_cut_scaled(cut, scale, cap_uv):
    mesh, point, normal = cut
    far = scaled_by(mesh, scale)
    exponent = unit_exponent(far.positions)
    assert exponent != 0  # the strategy's scales all reach outside the range cut as it is
    result = slice_mesh(far, point * scale, normal, cap_uv=cap_uv)
    # The same mesh brought to unit size by a power of two, cut as it is:
    unit, unit_point = scaled_by(far, 1.0, exponent), np.ldexp(point * scale, exponent)
    # World-space cap UVs are in the far mesh's units: one of them is 2**exponent unit-size units.
    expected = slice_mesh(unit, unit_point, normal, cap_uv=cap_uv, cap_uv_size=np.ldexp(1.0, exponent))
    assert_same_halves(result, expected, -exponent)
    assert slice_problems(unit, expected, unit_point, normal, tolerance=TOLERANCE) == []


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("size", [1e-37, 2e-30, 1e-12, 1e25, 1e38])
def test_tiny_and_huge_cubes_are_cut_not_missed(size, dtype):
    mesh = MeshData((cube().positions * (size / 2)).astype(dtype), cube().corner_verts, cube().face_offsets)
    point, normal = np.array([0.1, -0.2, 0.3]) * size / 2, (0.2, 0.1, 1.0)
    result = slice_mesh(mesh, point, normal)
    assert not result.missed and result.cap_loops == 1 and result.crossings == 4
    exponent = unit_exponent(mesh.positions)
    for half in (result.upper, result.lower):
        assert half.positions.dtype == dtype
        unit = scaled_by(half, 1.0, exponent)
        assert is_closed_manifold(unit)
        assert np.abs(unit.positions).max() <= np.abs(np.ldexp(mesh.positions, exponent)).max() * (1 + 1e-7)
    volumes = [signed_volume(scaled_by(h, 1.0, exponent)) for h in (result.upper, result.lower)]
    assert sum(volumes) == pytest.approx(signed_volume(scaled_by(mesh, 1.0, exponent)), rel=1e-6)
    assert min(volumes) > 0


def test_tiny_mesh_data_under_a_large_object_scale_keeps_its_world_cap_uvs():
    sphere = uv_sphere(16, 8)
    scale = 2.0**-100
    tiny = scaled_by(sphere, scale)
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    world = np.eye(4)
    world[:3, :3], world[:3, 3] = rotation / scale, (1.0, 2.0, 3.0)  # the object's matrix_world
    options = {"cap_uv": "WORLD", "cap_uv_size": 0.5}
    result = slice_mesh(tiny, np.array([0.0, 0.0, 0.25]) * scale, (0.3, 0.1, 1.0), uv_matrix=world, **options)
    unit_world = world.copy()
    unit_world[:3, :3] = rotation
    expected = slice_mesh(sphere, (0.0, 0.0, 0.25), (0.3, 0.1, 1.0), uv_matrix=unit_world, **options)
    for half, other in ((result.upper, expected.upper), (result.lower, expected.lower)):
        assert half.num_faces == other.num_faces > 0
        np.testing.assert_allclose(half.attributes["UVMap"].data, other.attributes["UVMap"].data, atol=1e-6)
