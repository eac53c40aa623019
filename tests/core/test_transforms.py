"""Bringing a world plane into an object's space (rotation, non-uniform scale, shear)."""

import numpy as np
import pytest

from blade_slice.core.mesh.transforms import determinant, inverse3, plane_to_local, transform_points, translation
from tests.support import primitives


def random_matrix(rng: np.random.Generator) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rng.normal(size=(3, 3)) + 2.0 * np.eye(3)  # rotation, scale and shear, invertible
    m[:3, 3] = rng.normal(size=3) * 5.0
    return m


@pytest.mark.parametrize("seed", range(20))
def test_local_plane_holds_the_same_points_and_sides(seed):
    rng = np.random.default_rng(seed)
    matrix = random_matrix(rng)
    point, normal = rng.normal(size=3), rng.normal(size=3)
    local_point, local_normal = plane_to_local(matrix, point, normal)
    assert np.linalg.norm(local_normal) == pytest.approx(1.0)

    local_points = rng.normal(size=(200, 3)) * 3.0
    world_points = transform_points(matrix, local_points)
    world_side = np.sign((world_points - point) @ normal)
    local_side = np.sign((local_points - local_point) @ local_normal)
    assert np.array_equal(world_side, local_side)

    # Points of the world plane land on the local plane.
    tangent = np.cross(normal, rng.normal(size=3))
    on_plane = point + np.outer(rng.normal(size=10), tangent)
    back = transform_points(np.linalg.inv(matrix), on_plane)
    assert np.allclose((back - local_point) @ local_normal, 0.0, atol=1e-9)


def test_singular_transform_is_refused():
    flat = np.diag([1.0, 1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="zero scale"):
        plane_to_local(flat, (0, 0, 0), (0, 0, 1))


def test_translation_moves_points():
    assert np.allclose(transform_points(translation((1, 2, 3)), np.zeros((1, 3))), [[1, 2, 3]])


def test_a_huge_normal_comes_out_unit_length_in_object_space():
    matrix = np.diag([2.0, 1.0, 0.5, 1.0])
    _, normal = plane_to_local(matrix, (0, 0, 0), (1e154, 1e154, 1e154))
    _, expected = plane_to_local(matrix, (0, 0, 0), (1, 1, 1))
    np.testing.assert_allclose(normal, expected, rtol=1e-12)


def test_determinant_and_inverse_of_3x3_matrices():
    rng = np.random.default_rng(7)
    for _ in range(50):
        linear = rng.normal(size=(3, 3))
        assert determinant(linear) == pytest.approx(np.linalg.det(linear), rel=1e-9, abs=1e-12)
        assert np.allclose(linear @ inverse3(linear), np.eye(3), atol=1e-8)
    c, s = np.cos(0.7), np.sin(0.7)
    scaled = np.diag([2.0, -3.0, 0.5]) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert determinant(scaled) == pytest.approx(-3.0)  # a rotation keeps volume: the scales' product


def test_a_moved_mesh_keeps_its_topology_and_attributes():
    mesh = primitives.uv_sphere(12, 6)
    mesh.add_attribute("heat", "POINT", np.arange(mesh.num_vertices, dtype=np.float32))
    moved = mesh.moved(mesh.positions + np.float32(2.5))
    np.testing.assert_array_equal(moved.positions, mesh.positions + np.float32(2.5))
    for name in ("corner_verts", "face_offsets", "edges", "corner_edges"):
        assert getattr(moved, name) is getattr(mesh, name)  # shared, not copied
    assert moved.attributes.keys() == mesh.attributes.keys()
    np.testing.assert_array_equal(moved.attributes["heat"].data, mesh.attributes["heat"].data)
    moved.validate()  # still a valid mesh: nothing was renumbered
