"""Plain numpy checks of mesh topology and geometry, shared by the core tests.

Each check works from the faces (corner_verts / face_offsets) so that it does
not trust the `edges` array of the mesh under test; `edges_match_faces` checks
that array separately.
"""

from __future__ import annotations

import numpy as np

from blade_slice.core.mesh_data import MeshData, corner_faces, next_corners


def _half_edges(mesh: MeshData) -> tuple[np.ndarray, np.ndarray]:
    """Each corner's directed edge: from its vertex to the next corner's vertex."""
    start = mesh.corner_verts.astype(np.int64)
    return start, start[next_corners(mesh.face_offsets)]


def _undirected_keys(mesh: MeshData, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.minimum(a, b) * mesh.num_vertices + np.maximum(a, b)


def is_closed_manifold(mesh: MeshData) -> bool:
    """Every edge is used by exactly two different faces, once in each direction
    (so the mesh is closed and consistently oriented). An empty mesh passes."""
    if mesh.num_corners == 0:
        return True
    start, end = _half_edges(mesh)
    n = mesh.num_vertices
    keys = start * n + end
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    if np.any(sorted_keys[1:] == sorted_keys[:-1]):
        return False  # the same directed edge twice: inconsistent winding or > 2 faces
    reverse = end * n + start
    position = np.searchsorted(sorted_keys, reverse)
    position = np.minimum(position, len(sorted_keys) - 1)
    if not np.all(sorted_keys[position] == reverse):
        return False  # an edge with no opposite half: boundary or flipped neighbour
    faces = corner_faces(mesh.face_offsets)
    return bool(np.all(faces[order[position]] != faces))


def edge_face_counts(mesh: MeshData) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected face edges as (E, 2) vertex pairs (low, high) and how many corners use each."""
    start, end = _half_edges(mesh)
    keys, counts = np.unique(_undirected_keys(mesh, start, end), return_counts=True)
    n = max(mesh.num_vertices, 1)
    return np.stack([keys // n, keys % n], axis=1), counts


def boundary_edge_count(mesh: MeshData) -> int:
    """Edges used by exactly one face."""
    return int(np.count_nonzero(edge_face_counts(mesh)[1] == 1))


def non_manifold_edge_count(mesh: MeshData) -> int:
    """Edges used by more than two faces."""
    return int(np.count_nonzero(edge_face_counts(mesh)[1] > 2))


def edges_match_faces(mesh: MeshData) -> bool:
    """`mesh.edges` holds each face edge exactly once (plus any loose edges) and
    every corner's `corner_edges` entry is the edge to the next corner's vertex."""
    if len(mesh.corner_edges) != mesh.num_corners:
        return False
    edge_keys = _undirected_keys(mesh, mesh.edges[:, 0].astype(np.int64), mesh.edges[:, 1].astype(np.int64))
    if len(np.unique(edge_keys)) != len(edge_keys):
        return False
    if mesh.num_corners == 0:
        return True
    if mesh.corner_edges.min() < 0 or mesh.corner_edges.max() >= mesh.num_edges:
        return False
    start, end = _half_edges(mesh)
    return bool(np.all(edge_keys[mesh.corner_edges] == _undirected_keys(mesh, start, end)))


def has_duplicate_vertices(mesh: MeshData, tol: float = 1e-9) -> bool:
    """Whether two vertices lie within `tol` of each other (Euclidean)."""
    positions = np.asarray(mesh.positions, dtype=np.float64)
    if len(positions) < 2:
        return False
    # Close points are close along any direction; an oblique one rarely ties, so
    # after sorting along it only a few neighbours need comparing.
    direction = np.array([1.0, 0.61803398875, 0.41421356237])
    direction /= np.linalg.norm(direction)
    order = np.argsort(positions @ direction)
    ordered = positions[order]
    projected = ordered @ direction
    for lag in range(1, len(ordered)):
        candidates = projected[lag:] - projected[:-lag] <= tol
        if not candidates.any():
            return False
        gaps = np.linalg.norm(ordered[lag:][candidates] - ordered[:-lag][candidates], axis=1)
        if np.any(gaps <= tol):
            return True
    return False


def face_normals_area_weighted(mesh: MeshData) -> np.ndarray:
    """Newell's vector area of each face, (F, 3): normal times area, exact for planar polygons."""
    p = np.asarray(mesh.positions, dtype=np.float64)[mesh.corner_verts]
    q = p[next_corners(mesh.face_offsets)]
    crossed = np.cross(p, q)
    faces = corner_faces(mesh.face_offsets)
    return 0.5 * np.stack([np.bincount(faces, crossed[:, k], mesh.num_faces) for k in range(3)], axis=1)


def face_area(mesh: MeshData) -> np.ndarray:
    """Area of each face, (F,)."""
    return np.linalg.norm(face_normals_area_weighted(mesh), axis=1)


def total_area(mesh: MeshData) -> float:
    return float(face_area(mesh).sum())


def euler_characteristic(mesh: MeshData) -> int:
    """V - E + F, with E the unique face edges (loose edges are ignored)."""
    return mesh.num_vertices - len(edge_face_counts(mesh)[1]) + mesh.num_faces


def signed_volume(mesh: MeshData) -> float:
    """Divergence-theorem volume from the Newell face vectors and face centroids
    (exact for closed meshes of planar faces; positive when faces point out)."""
    centroids = np.zeros((mesh.num_faces, 3))
    p = np.asarray(mesh.positions, dtype=np.float64)[mesh.corner_verts]
    faces = corner_faces(mesh.face_offsets)
    for k in range(3):
        centroids[:, k] = np.bincount(faces, p[:, k], mesh.num_faces)
    centroids /= np.maximum(mesh.face_sizes, 1)[:, None]
    return float(np.einsum("ij,ij->", face_normals_area_weighted(mesh), centroids) / 3.0)
