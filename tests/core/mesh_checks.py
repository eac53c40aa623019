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


def _segment_distances(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Distances between 2D segments a0-a1 and b0-b1, row by row (0 where they cross)."""
    def point_segment(p, s0, s1):
        d = s1 - s0
        t = np.clip(np.einsum("ij,ij->i", p - s0, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
        return np.linalg.norm(s0 + t[:, None] * d - p, axis=1)

    def orient(p, q, r):
        return np.sign((q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0]))

    crossing = (orient(a0, a1, b0) * orient(a0, a1, b1) < 0) & (orient(b0, b1, a0) * orient(b0, b1, a1) < 0)
    ends = np.minimum.reduce([point_segment(a0, b0, b1), point_segment(a1, b0, b1),
                              point_segment(b0, a0, a1), point_segment(b1, a0, a1)])
    return np.where(crossing, 0.0, ends)


def non_simple_faces(mesh: MeshData, faces=None, tol: float = 1e-9) -> np.ndarray:
    """Faces (of `faces`, default all) that are not simple polygons: a vertex used twice, or two
    edges that are not neighbours around the face crossing or coming within `tol` times the
    face's size of each other (seen along the face normal). Faces are assumed planar."""
    faces = np.arange(mesh.num_faces) if faces is None else np.asarray(faces, dtype=np.int64)
    normals = face_normals_area_weighted(mesh)
    positions = np.asarray(mesh.positions, dtype=np.float64)
    bad = []
    for f in faces.tolist():
        verts = mesh.corner_verts[mesh.face_offsets[f]:mesh.face_offsets[f + 1]]
        if len(np.unique(verts)) != len(verts):
            bad.append(f)
            continue
        k = len(verts)
        if k == 3:
            continue
        n = normals[f] / max(np.linalg.norm(normals[f]), 1e-300)
        u = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
        u /= np.linalg.norm(u)
        xy = positions[verts] @ np.stack([u, np.cross(n, u)], axis=1)
        i, j = np.triu_indices(k, 2)
        keep = ~((i == 0) & (j == k - 1))
        i, j = i[keep], j[keep]
        size = float(np.ptp(xy, axis=0).max())
        gaps = _segment_distances(xy[i], xy[(i + 1) % k], xy[j], xy[(j + 1) % k])
        if np.any(gaps <= tol * size):
            bad.append(f)
    return np.asarray(bad, dtype=np.int64)
