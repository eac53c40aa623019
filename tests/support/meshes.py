"""Test meshes: a hollow solid and the test attributes whose values a cut can be checked against."""

from __future__ import annotations

import dataclasses

import numpy as np

from blade_slice.core.mesh.mesh_data import MeshData
from tests.support.primitives import _check_positive, cube, flip_faces, join_meshes, uv_sphere


def shell_in_shell(
    outer_size: float = 2.0, inner_size: float = 1.0, shape: str = "BOX", segments: int = 32, rings: int = 16
) -> MeshData:
    """A hollow solid: a closed outer shell around a smaller, inward-facing inner one.

    `shape` is "BOX" (sizes are cube edges) or "SPHERE" (sizes are diameters;
    `segments` and `rings` as in `uv_sphere`). Both shells are centred at the origin.
    """
    _check_positive(outer_size=outer_size, inner_size=inner_size)
    if inner_size >= outer_size:
        raise ValueError(f"inner_size {inner_size} must be less than outer_size {outer_size}")
    if shape == "BOX":
        outer, inner = cube(outer_size), cube(inner_size)
    elif shape == "SPHERE":
        outer = uv_sphere(segments, rings, 0.5 * outer_size)
        inner = uv_sphere(segments, rings, 0.5 * inner_size)
    else:
        raise ValueError(f"shape must be 'BOX' or 'SPHERE', got {shape!r}")
    return join_meshes(outer, flip_faces(inner))


# Affine fields of the vertex position: value = position @ weights + bias.
AFFINE_TEST_FIELDS = {
    "test_point_float": ("POINT", "FLOAT", np.array([[0.5], [-1.25], [2.0]]), np.array([0.25])),
    "test_point_vector": (
        "POINT",
        "FLOAT_VECTOR",
        np.array([[1.0, 0.0, 0.5], [0.0, -2.0, 0.25], [0.75, 0.5, 1.0]]),
        np.array([0.1, -0.2, 0.3]),
    ),
    "test_corner_color": (
        "CORNER",
        "FLOAT_COLOR",
        np.array([[0.25, 0.0, 0.1, 0.0], [0.0, 0.25, 0.1, 0.0], [0.1, 0.0, 0.25, 0.0]]),
        np.array([0.5, 0.5, 0.5, 1.0]),
    ),
}


def affine_test_field(name: str, positions: np.ndarray) -> np.ndarray:
    """The value the affine test attribute `name` has at `positions` ((N, 3)).

    Interpolating along an edge keeps an affine field exact, so a sliced mesh's
    new vertices and corners can be checked against this.
    """
    if name not in AFFINE_TEST_FIELDS:
        raise ValueError(f"{name!r} is not one of the affine test fields {sorted(AFFINE_TEST_FIELDS)}")
    _, _, weights, bias = AFFINE_TEST_FIELDS[name]
    values = np.asarray(positions, dtype=np.float64) @ weights + bias
    return values[:, 0] if values.shape[1] == 1 else values


def add_test_attributes(mesh: MeshData, rng: np.random.Generator | None = None) -> MeshData:
    """Attach one attribute of each kind to `mesh` (in place) and return it.

    Float POINT and CORNER attributes are the affine `AFFINE_TEST_FIELDS` of the
    (corner's) vertex position, stored as float32 like Blender; the others are
    random from `rng`: "test_face_int" (FACE INT), "test_edge_float" (EDGE FLOAT),
    "test_point_bool" (POINT BOOLEAN).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    for name, (domain, data_type, _, _) in AFFINE_TEST_FIELDS.items():
        points = mesh.positions if domain == "POINT" else mesh.positions[mesh.corner_verts]
        mesh.add_attribute(name, domain, affine_test_field(name, points).astype(np.float32), data_type)
    mesh.add_attribute("test_face_int", "FACE", rng.integers(-1000, 1000, mesh.num_faces).astype(np.int32), "INT")
    mesh.add_attribute("test_edge_float", "EDGE", rng.random(mesh.num_edges).astype(np.float32), "FLOAT")
    mesh.add_attribute("test_point_bool", "POINT", rng.random(mesh.num_vertices) < 0.5, "BOOLEAN")
    return mesh


def moved(mesh: MeshData, offset) -> MeshData:
    """A copy of `mesh` moved by `offset`, with the same topology and attributes."""
    return dataclasses.replace(mesh, positions=mesh.positions + offset, attributes=dict(mesh.attributes))
