"""Plain numpy checks of mesh topology and geometry, shared by the core tests.

Each check works from the faces (corner_verts / face_offsets) so that it does
not trust the `edges` array of the mesh under test; `edges_match_faces` checks
that array separately.
"""

from __future__ import annotations

import numpy as np

from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.ragged import corner_faces, next_corners, pair_keys


def _half_edges(mesh: MeshData) -> tuple[np.ndarray, np.ndarray]:
    """Each corner's directed edge: from its vertex to the next corner's vertex."""
    start = mesh.corner_verts.astype(np.int64)
    return start, start[next_corners(mesh.face_offsets)]


def _undirected_keys(mesh: MeshData, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return pair_keys(a, b, mesh.num_vertices)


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
        # Nearly collinear points count as collinear, so rounding cannot make two segments on one line cross.
        area = (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
        scale = np.linalg.norm(q - p, axis=1) * np.linalg.norm(r - p, axis=1)
        return np.where(np.abs(area) <= 1e-12 * scale, 0.0, np.sign(area))

    crossing = (orient(a0, a1, b0) * orient(a0, a1, b1) < 0) & (orient(b0, b1, a0) * orient(b0, b1, a1) < 0)
    ends = np.minimum.reduce(
        [point_segment(a0, b0, b1), point_segment(a1, b0, b1), point_segment(b0, a0, a1), point_segment(b1, a0, a1)]
    )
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
        verts = mesh.corner_verts[mesh.face_offsets[f] : mesh.face_offsets[f + 1]]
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


def slice_problems(
    mesh: MeshData, result, plane_point, plane_normal, closed: bool = True, tolerance: float = 1e-6
) -> list[str]:
    """What is wrong with `result = slice_mesh(mesh, plane_point, plane_normal)`, as messages.

    Every half: valid, `edges` matching its faces, no two vertices in one place, every
    non-cap face on its own side of the plane, every face (other than triangles, which
    cannot fail) a simple polygon, cap faces on the plane. Both: the side faces' area is
    the input's. With `closed` (a closed, outward-facing input): each half is a closed,
    consistently oriented 2-manifold of positive volume, its cap faces face away from it,
    the volumes add up to the input's and the two caps have the same area.
    """
    normal = np.asarray(plane_normal, dtype=np.float64)
    normal = normal / np.linalg.norm(normal)
    offset = float(np.asarray(plane_point, dtype=np.float64) @ normal)
    size = max(float(np.ptp(mesh.positions, axis=0).max()), 1e-300) if mesh.num_vertices else 1.0
    problems = []
    side_area = 0.0
    volumes = []
    cap_areas = []
    for name, half, cap_faces, sign in (
        ("upper", result.upper, result.upper_cap_faces, 1),
        ("lower", result.lower, result.lower_cap_faces, -1),
    ):
        try:
            half.validate()
        except ValueError as error:
            problems.append(f"{name}: invalid: {error}")
            continue
        if not edges_match_faces(half):
            problems.append(f"{name}: edges do not match the faces")
        if has_duplicate_vertices(half, 1e-9 * size):
            problems.append(f"{name}: duplicate vertices")
        is_cap = np.zeros(half.num_faces, dtype=bool)
        is_cap[cap_faces] = True
        distance = np.asarray(half.positions, dtype=np.float64) @ normal - offset
        corner_distance = distance[half.corner_verts] * sign
        faces = corner_faces(half.face_offsets)
        lowest = np.full(half.num_faces, np.inf)
        np.minimum.at(lowest, faces, corner_distance)
        if np.any(lowest[~is_cap] < -tolerance * size):
            problems.append(
                f"{name}: faces {np.flatnonzero(~is_cap & (lowest < -tolerance * size)).tolist()} "
                "reach across the plane"
            )
        cap_corners = is_cap[faces]
        if np.any(np.abs(corner_distance[cap_corners]) > tolerance * size):
            problems.append(f"{name}: cap vertices off the plane")
        vector_areas = face_normals_area_weighted(half)
        areas = np.linalg.norm(vector_areas, axis=1)
        facing = vector_areas[is_cap] @ (-sign * normal)
        # Vertices snapped to the plane may sit up to the tolerance off it, tilting small caps a little.
        # (In an open mesh a closed loop may be a hole whose outline is open: its cap faces the hole's way.)
        if closed and np.any(facing < areas[is_cap] * (1 - 1e-6) - 1e-12 * size**2):
            problems.append(f"{name}: cap faces not facing away from the half")
        side_area += float(areas[~is_cap].sum())
        cap_areas.append(float(areas[is_cap].sum()))
        candidates = np.flatnonzero(half.face_sizes > 3)
        bad = non_simple_faces(half, candidates)
        if len(bad):
            problems.append(f"{name}: faces {bad.tolist()} are not simple polygons")
        if closed and half.num_faces:
            if not is_closed_manifold(half):
                problems.append(f"{name}: not a closed consistently oriented manifold")
            volumes.append(signed_volume(half))
            if volumes[-1] <= 0:
                problems.append(f"{name}: volume {volumes[-1]} is not positive")
    input_area = total_area(mesh)
    if abs(side_area - input_area) > 1e-9 * max(input_area, size**2):
        problems.append(f"side area {side_area} differs from the input's {input_area}")
    if closed:
        if len(cap_areas) == 2 and abs(cap_areas[0] - cap_areas[1]) > 1e-9 * max(input_area, size**2):
            problems.append(f"cap areas differ: {cap_areas}")
        input_volume = signed_volume(mesh)
        if abs(sum(volumes) - input_volume) > 1e-9 * abs(input_volume):
            problems.append(f"volumes {volumes} do not add up to the input's {input_volume}")
    return problems


def vertex_sources(mesh: MeshData, half: MeshData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each vertex of `half` (a piece of `mesh`) comes from: input vertices `a`, `b` and
    the fraction `t` along the edge from `a` to `b` (`a == b`, `t == 0` for a kept vertex).

    Kept vertices are found by exact position, new ones on the input edge passing
    nearest to them; meant for small test meshes (it compares every pair).
    """
    positions = np.asarray(mesh.positions, dtype=np.float64)
    points = np.asarray(half.positions, dtype=np.float64)
    lookup = {tuple(p): i for i, p in enumerate(positions.tolist())}
    a = np.array([lookup.get(tuple(p), -1) for p in points.tolist()], dtype=np.int64)
    b = a.copy()
    t = np.zeros(len(points))
    new = np.flatnonzero(a < 0)
    if len(new):
        e0, e1 = positions[mesh.edges[:, 0]], positions[mesh.edges[:, 1]]
        d = e1 - e0
        rel = points[new][:, None, :] - e0[None]
        s = np.clip(np.einsum("pek,ek->pe", rel, d) / np.einsum("ek,ek->e", d, d), 0.0, 1.0)
        gap = np.linalg.norm(rel - s[..., None] * d[None], axis=2)
        nearest = np.argmin(gap, axis=1)
        a[new] = mesh.edges[nearest, 0]
        b[new] = mesh.edges[nearest, 1]
        t[new] = s[np.arange(len(new)), nearest]
    return a, b, t


def halves(result) -> tuple[tuple[MeshData, np.ndarray], tuple[MeshData, np.ndarray]]:
    """((upper, upper cap faces), (lower, lower cap faces)) of a SliceResult."""
    return ((result.upper, result.upper_cap_faces), (result.lower, result.lower_cap_faces))


def checked_slice(mesh: MeshData, plane_point, plane_normal, **options):
    """`slice_mesh` of a closed, outward-facing mesh, asserting that `slice_problems` finds nothing."""
    from blade_slice.core.slice.slicer import slice_mesh

    result = slice_mesh(mesh, plane_point, plane_normal, **options)
    problems = slice_problems(mesh, result, plane_point, plane_normal)
    assert problems == [], problems
    return result


def tag_source_faces(mesh: MeshData) -> MeshData:
    """Add a FACE attribute "source_face" holding each face's index, to find a face's pieces after a cut."""
    mesh.add_attribute("source_face", "FACE", np.arange(mesh.num_faces, dtype=np.int32), "INT")
    return mesh


# -- meshes split at seams, and checks by position ------------------------------------


def unwelded(mesh: MeshData, by: str = "FACE") -> MeshData:
    """The mesh with its vertices split as glTF and FBX split them: with `by="FACE"` every face
    gets vertices of its own (flat shading); with the name of a CORNER attribute, a vertex is split
    wherever its corners hold different values (UV seams). CORNER and FACE attributes are kept,
    POINT ones copied to every copy; EDGE ones are dropped, since the edges are derived anew."""
    faces = corner_faces(mesh.face_offsets)
    if by == "FACE":
        tag = faces
    else:
        values = np.ascontiguousarray(mesh.attributes[by].data)
        _, tag = np.unique(
            values.view(np.dtype((np.void, values.itemsize * values.shape[1]))).reshape(-1), return_inverse=True
        )
    keys = np.stack([mesh.corner_verts.astype(np.int64), tag.reshape(-1).astype(np.int64)], axis=1)
    unique_keys, corner_verts = np.unique(keys, axis=0, return_inverse=True)
    source = unique_keys[:, 0]
    split = MeshData(mesh.positions[source], corner_verts.reshape(-1), mesh.face_offsets)
    for name, attr in mesh.attributes.items():
        if attr.domain == "POINT":
            split.attributes[name] = attr.with_data(attr.data[source])
        elif attr.domain in ("CORNER", "FACE"):
            split.attributes[name] = attr.with_data(attr.data.copy())
    return split


def nudged_duplicates(mesh: MeshData, seed: int = 0) -> MeshData:
    """The mesh in float32 with every vertex that shares its position with an earlier one moved by one
    float32 step in one coordinate: duplicates equal only up to float32 rounding."""
    positions = mesh.positions.astype(np.float32)
    _, first = np.unique(positions, axis=0, return_index=True)
    later = np.setdiff1d(np.arange(mesh.num_vertices), first)
    rng = np.random.default_rng(seed)
    axis = rng.integers(0, 3, len(later))
    direction = np.where(rng.random(len(later)) < 0.5, -np.inf, np.inf).astype(np.float32)
    positions[later, axis] = np.nextafter(positions[later, axis], direction)
    return MeshData(
        positions, mesh.corner_verts, mesh.face_offsets, mesh.edges, mesh.corner_edges, dict(mesh.attributes)
    )


def position_labels(mesh: MeshData, tol: float) -> np.ndarray:
    """For each vertex, a label per point: vertices within `tol` of each other (Euclidean), directly or
    through others, share it. Meant for small test meshes (a sweep along x in plain Python)."""
    positions = np.asarray(mesh.positions, dtype=np.float64)
    parent = list(range(len(positions)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    by_x = np.argsort(positions[:, 0], kind="stable")
    xs = positions[by_x, 0]
    for k, i in enumerate(by_x.tolist()):
        stop = np.searchsorted(xs, xs[k] + tol, side="right")
        for j in by_x[k + 1 : stop].tolist():
            if np.linalg.norm(positions[i] - positions[j]) <= tol:
                parent[root(i)] = root(j)
    return np.array([root(i) for i in range(len(positions))], dtype=np.int64)


def welded_copy(mesh: MeshData, tol: float = 0.0) -> MeshData:
    """The faces of `mesh` on one vertex per position (as Blender's Merge by Distance does)."""
    labels = position_labels(mesh, tol)
    _, first, vertex_of = np.unique(labels, return_index=True, return_inverse=True)
    return MeshData(
        np.asarray(mesh.positions, dtype=np.float64)[first], vertex_of.reshape(-1)[mesh.corner_verts], mesh.face_offsets
    )


def open_edges_by_position(mesh: MeshData, tol: float = 0.0) -> int:
    """Edges, with vertices taken by position, that the faces do not use as often one way as the other:
    zero for a closed, consistently oriented surface, however it is split at seams or self-overlaps."""
    if mesh.num_corners == 0:
        return 0
    labels = position_labels(mesh, tol)
    start, end = labels[mesh.corner_verts], labels[mesh.corner_verts[next_corners(mesh.face_offsets)]]
    proper = start != end
    start, end = start[proper], end[proper]
    n = len(labels)
    keys, counts = np.unique(start * n + end, return_counts=True)
    reverse = (keys % n) * n + keys // n
    at = np.minimum(np.searchsorted(keys, reverse), len(keys) - 1)
    opposite = np.where(keys[at] == reverse, counts[at], 0)
    # Each unbalanced undirected edge shows up under both of its keys (or once if one way is missing).
    unbalanced = keys[counts != opposite]
    return len(np.unique(np.minimum(unbalanced // n, unbalanced % n) * n + np.maximum(unbalanced // n, unbalanced % n)))
