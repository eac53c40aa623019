"""What a cut says about the faces each half keeps whole, and the fracture's volumes built on it: a half's
first faces are the input's kept faces, in order (their corners' positions and every face attribute), and a
planes shatter's pieces get the volume and centre of mass `mass.volume_and_center` measures on them."""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pytest

from blade_slice.core.fracture.moments import FaceMoments
from blade_slice.core.fracture.planes import shatter_mesh
from blade_slice.core.mesh.mass import column_ranges, volume_and_center
from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.slice.slicer import slice_mesh
from tests.support import primitives
from tests.support.reference_models import REFERENCE_MODELS, reference_model


def _face_corner_positions(mesh: MeshData, faces: np.ndarray) -> list[np.ndarray]:
    offsets = mesh.face_offsets
    return [mesh.positions[mesh.corner_verts[offsets[f] : offsets[f + 1]]] for f in faces]


def _meshes():
    quads = primitives.uv_sphere(24, 12)
    quads.add_attribute("ids", "FACE", np.arange(quads.num_faces, dtype=np.int32), "INT")
    return [reference_model(name) for name in REFERENCE_MODELS] + [quads]


@pytest.mark.parametrize("mesh", _meshes(), ids=[*REFERENCE_MODELS, "quad sphere"])
def test_a_halfs_first_faces_are_the_input_faces_it_keeps_whole(mesh):
    rng = np.random.default_rng(3)
    lo, hi = column_ranges(mesh.positions)
    for _ in range(6):
        normal = rng.normal(size=3)
        cut = slice_mesh(mesh, lo + rng.random(3) * (hi - lo), normal, planar=True)
        for half, kept in ((cut.upper, cut.upper_kept_faces), (cut.lower, cut.lower_kept_faces)):
            assert kept is not None and kept.dtype == np.intp
            assert (np.diff(kept) > 0).all() and (len(kept) == 0 or 0 <= kept[0] <= kept[-1] < mesh.num_faces)
            faces = kept
            assert half.num_faces >= len(faces)
            for ours, theirs in zip(
                _face_corner_positions(half, range(len(faces))), _face_corner_positions(mesh, faces)
            ):
                np.testing.assert_array_equal(ours, theirs)
            for name, attr in mesh.attributes.items():
                if attr.domain == "FACE":
                    np.testing.assert_array_equal(half.attributes[name].data[: len(faces)], attr.data[faces])
        # A face is kept whole by at most one half, unless it lies in the plane (none here: random planes).
        assert not np.intersect1d(cut.upper_kept_faces, cut.lower_kept_faces).size


def test_the_upper_half_alone_keeps_no_face_for_the_lower_one():
    mesh = primitives.uv_sphere(16, 8, triangulate=True)
    cut = slice_mesh(mesh, (0.1, 0.0, 0.0), (1.0, 0.2, 0.0), keep="UPPER")
    assert len(cut.upper_kept_faces) and not len(cut.lower_kept_faces)


def test_a_miss_keeps_every_face_in_the_half_that_is_the_mesh():
    mesh = primitives.uv_sphere(16, 8, triangulate=True)
    cut = slice_mesh(mesh, (0.0, 0.0, 5.0), (0.0, 0.0, 1.0))
    assert cut.missed and cut.lower is mesh
    np.testing.assert_array_equal(cut.lower_kept_faces, np.arange(mesh.num_faces))
    assert not len(cut.upper_kept_faces)


def test_a_cut_that_fans_non_planar_faces_gives_no_kept_faces():
    mesh = primitives.uv_sphere(24, 12)
    jitter = np.random.default_rng(0).uniform(-0.02, 0.02, mesh.positions.shape)
    bent = MeshData(mesh.positions + jitter, mesh.corner_verts, mesh.face_offsets)
    cut = slice_mesh(bent, (0.05, 0.0, 0.0), (1.0, 0.3, 0.1))
    assert cut.upper_kept_faces is None and cut.lower_kept_faces is None


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_moments_carried_through_a_cut_give_each_halfs_volume_and_centre(name):
    mesh = reference_model(name)
    volume, center = volume_and_center(mesh)
    moments = FaceMoments.of(mesh, center)
    assert moments.volume_and_center(partial(column_ranges, mesh.positions), math.inf)[0] == pytest.approx(
        volume, rel=1e-12
    )
    cut = slice_mesh(mesh, center, (0.3, -0.5, 0.8), planar=True)
    halves = [(cut.upper, cut.upper_kept_faces), (cut.lower, cut.lower_kept_faces)]
    for (half, _), carried in zip(halves, moments.of_halves(halves)):
        assert carried.values.shape == (4, half.num_faces)
        got_volume, got_center = carried.volume_and_center(partial(column_ranges, half.positions), math.inf)
        want_volume, want_center = volume_and_center(half)
        assert got_volume == pytest.approx(want_volume, rel=1e-12)
        np.testing.assert_allclose(got_center, want_center, rtol=0, atol=1e-12 * float(np.ptp(mesh.positions)))


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_a_planes_shatters_pieces_carry_their_measured_volume_and_centre(name):
    mesh = reference_model(name)
    result = shatter_mesh(mesh, 12, seed=2)
    scale = float(np.ptp(mesh.positions))
    for piece in result.pieces:
        volume, center = volume_and_center(piece.mesh)
        assert piece.volume == pytest.approx(volume, rel=1e-10, abs=1e-12 * scale**3)
        np.testing.assert_allclose(piece.center, center, rtol=0, atol=1e-10 * scale)
        assert piece.moments is None  # finished pieces drop what only the cuts need
