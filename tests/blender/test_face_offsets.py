"""Face offsets read and written as one array must be what Blender's own `loop_start` gives and takes."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.mesh import face_offsets  # noqa: E402
from blade_slice.mesh.face_offsets import read_face_offsets, write_face_offsets  # noqa: E402


def rna_offsets(mesh) -> np.ndarray:
    starts = np.empty(len(mesh.polygons), np.int32)
    mesh.polygons.foreach_get("loop_start", starts)
    return np.append(starts, np.int32(len(mesh.loops)))


def mixed_sizes(faces: int, seed: int = 0) -> np.ndarray:
    sizes = np.random.default_rng(seed).integers(3, 8, faces)
    return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int32)


def blank_mesh(offsets: np.ndarray):
    """A mesh with the faces' and corners' room made, as `write_mesh` makes it, its corners a fan each."""
    mesh = bpy.data.meshes.new("offsets")
    corners = int(offsets[-1])
    mesh.vertices.add(corners)
    mesh.loops.add(corners)
    mesh.polygons.add(len(offsets) - 1)
    mesh.attributes[".corner_vert"].data.foreach_set("value", np.arange(corners, dtype=np.int32))
    return mesh


@pytest.fixture(params=["stored", "rna"])
def path(request, monkeypatch):
    """Each test runs on the stored array and on the RNA path used where it is not laid out as expected."""
    if request.param == "rna":
        monkeypatch.setattr(face_offsets, "_stored_offsets", lambda mesh: None)
    return request.param


def assert_path_taken(path, mesh):
    """On the stored path, the offsets must really be found in place (not fall back unseen)."""
    if path == "stored":
        assert face_offsets._stored_offsets(mesh) is not None


@pytest.mark.parametrize("faces", [1, 2, 5, 4000])
def test_written_offsets_are_blenders_loop_starts(path, faces):
    offsets = mixed_sizes(faces, seed=faces)
    mesh = blank_mesh(offsets)
    assert_path_taken(path, mesh)
    write_face_offsets(mesh, offsets)
    mesh.update(calc_edges=True)
    assert np.array_equal(rna_offsets(mesh), offsets)
    totals = np.empty(faces, np.int32)
    mesh.polygons.foreach_get("loop_total", totals)
    assert np.array_equal(totals, np.diff(offsets))
    assert mesh.validate(verbose=True) is False
    assert np.array_equal(read_face_offsets(mesh), offsets)


@pytest.mark.parametrize("kind", ["cube", "cylinder", "monkey", "ico_sphere"])
def test_read_offsets_of_blenders_meshes(path, add_primitive, kind):
    """Quads, n-gons (the cylinder's caps) and triangles, as Blender built them."""
    mesh = add_primitive(kind).data
    assert_path_taken(path, mesh)
    assert np.array_equal(read_face_offsets(mesh), rna_offsets(mesh))


def test_a_copy_shares_nothing_it_is_written_through(path):
    """Blender shares a copied mesh's arrays until one is written: writing the copy leaves the original."""
    offsets = mixed_sizes(50)
    original = blank_mesh(offsets)
    write_face_offsets(original, offsets)
    copy = original.copy()
    reversed_sizes = np.concatenate([[0], np.cumsum(np.diff(offsets)[::-1])]).astype(np.int32)
    write_face_offsets(copy, reversed_sizes)
    assert np.array_equal(rna_offsets(original), offsets)
    assert np.array_equal(rna_offsets(copy), reversed_sizes)


def test_a_mesh_without_faces():
    mesh = bpy.data.meshes.new("empty")
    mesh.vertices.add(3)
    write_face_offsets(mesh, np.zeros(1, np.int32))
    assert np.array_equal(read_face_offsets(mesh), np.zeros(1, np.int32))
