"""Test and benchmark meshes built with numpy.

Every generator returns a welded `MeshData` (no duplicate vertices) with float64
positions and faces wound counter-clockwise seen from outside, so normals point
out and a closed mesh has a positive volume. Grid-like shapes are built from one
quad grid whose corners go one step along the first grid axis, then one along
the second, so a face's normal is d/da x d/db; each generator picks its axes so
that this points outward.
"""

from __future__ import annotations

import numpy as np

from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.ragged import offsets_from_sizes

# Corner offsets (da, db) of one grid quad, in winding order.
_QUAD_CORNERS = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
# A quad's corners split into two triangles along its 0-2 diagonal.
_QUAD_TRIANGLES = np.array([0, 1, 2, 0, 2, 3])


def _quad_grid(na: int, nb: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid coordinates (a, b), each (na * nb, 4), of the corners of an na x nb block of quads."""
    a, b = np.meshgrid(np.arange(na), np.arange(nb), indexing="ij")
    return a.reshape(-1, 1) + _QUAD_CORNERS[:, 0], b.reshape(-1, 1) + _QUAD_CORNERS[:, 1]


def _uniform_mesh(positions: np.ndarray, faces: np.ndarray) -> MeshData:
    """A mesh whose faces, rows of `faces`, all have the same corner count."""
    count, size = faces.shape
    return MeshData(positions, faces.reshape(-1), np.arange(count + 1, dtype=np.int64) * size)


def _uv_map(mesh: MeshData, u: np.ndarray, v: np.ndarray) -> None:
    uv = np.stack([u.reshape(-1), v.reshape(-1)], axis=1).astype(np.float32)
    mesh.add_attribute("UVMap", "CORNER", uv, "FLOAT2")


def _check_count(name: str, value: int, minimum: int) -> None:
    if int(value) != value or value < minimum:
        raise ValueError(f"{name} must be an integer of at least {minimum}, got {value!r}")


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a positive number, got {value!r}")


# -- prisms ------------------------------------------------------------------


def prism(profile: np.ndarray, depth: float = 2.0) -> MeshData:
    """Extrude the polygon `profile` ((N, 2) XY points, may be concave) along Z.

    The result spans z = -depth/2 .. depth/2 and has two N-gon caps and N side
    quads. A clockwise profile is reversed; a profile of zero area raises.
    """
    profile = np.asarray(profile, dtype=np.float64)
    if profile.ndim != 2 or profile.shape[1] != 2 or len(profile) < 3:
        raise ValueError(f"profile must be an (N, 2) array with N >= 3, got shape {profile.shape}")
    if not np.isfinite(profile).all():
        raise ValueError("profile has a NaN or infinite point")
    _check_positive(depth=depth)
    x, y = profile[:, 0], profile[:, 1]
    signed_area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    if signed_area == 0:
        raise ValueError("profile has zero area")
    if signed_area < 0:
        profile = profile[::-1]
    n = len(profile)
    z = np.repeat([-0.5 * depth, 0.5 * depth], n)
    positions = np.column_stack([np.tile(profile, (2, 1)), z])
    # Side quads: a runs along the counter-clockwise profile, b up Z, so the normal points out.
    a, b = _quad_grid(n, 1)
    sides = b * n + a % n
    top = np.arange(n, 2 * n)
    bottom = np.arange(n)[::-1]
    corner_verts = np.concatenate([top, bottom, sides.reshape(-1)])
    sizes = np.concatenate([[n, n], np.full(n, 4)])
    return MeshData(positions, corner_verts, offsets_from_sizes(sizes))


def cube(size: float = 2.0) -> MeshData:
    """An axis-aligned cube of edge `size` centred at the origin: 8 vertices, 6 quads."""
    _check_positive(size=size)
    half = 0.5 * size
    return prism(np.array([[-half, -half], [half, -half], [half, half], [-half, half]]), size)


def cylinder(vertices: int = 32, radius: float = 1.0, depth: float = 2.0) -> MeshData:
    """A Z-axis cylinder like Blender's: `vertices` side quads and two n-gon caps."""
    _check_count("vertices", vertices, 3)
    _check_positive(radius=radius)
    angle = 2.0 * np.pi * np.arange(vertices) / vertices
    return prism(radius * np.column_stack([np.cos(angle), np.sin(angle)]), depth)


def c_prism(
    width: float = 2.0, height: float = 2.0, depth: float = 1.0, thickness: float = 0.5, gap: float = 1.0
) -> MeshData:
    """A C-shaped prism: a `width` x `height` rectangle (X, Y) with a notch `gap` high
    cut in from +X, leaving a back wall `thickness` wide at -X; extruded `depth` along Z.

    Its caps are single concave octagons; its cross-section area is
    width * height - (width - thickness) * gap.
    """
    _check_positive(width=width, height=height, thickness=thickness, gap=gap)
    if thickness >= width:
        raise ValueError(f"thickness {thickness} must be less than width {width}")
    if gap >= height:
        raise ValueError(f"gap {gap} must be less than height {height}")
    w, h, g = 0.5 * width, 0.5 * height, 0.5 * gap
    inner = -w + thickness
    profile = [(-w, -h), (w, -h), (w, -g), (inner, -g), (inner, g), (w, g), (w, h), (-w, h)]
    return prism(np.array(profile), depth)


# -- surfaces of revolution -------------------------------------------------


def uv_sphere(segments: int = 32, rings: int = 16, radius: float = 1.0, triangulate: bool = False) -> MeshData:
    """A UV sphere like Blender's: quads plus a triangle fan at each pole.

    Vertices: segments * (rings - 1) + 2; faces: segments * rings, or with
    `triangulate` (each quad split in two) 2 * segments * (rings - 1) triangles.
    "UVMap" has u = longitude / 360 deg and v = 0 at the south pole to 1 at the
    north; the seam is the meridian through +X, where corners get u = 0 or 1 by
    face so that each face's UVs are continuous.
    """
    _check_count("segments", segments, 3)
    _check_count("rings", rings, 3)
    _check_positive(radius=radius)
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2.0 * np.pi * np.arange(segments) / segments
    ring_points = np.stack(
        [
            np.outer(np.sin(theta), np.cos(phi)),
            np.outer(np.sin(theta), np.sin(phi)),
            np.repeat(np.cos(theta)[:, None], segments, axis=1),
        ],
        axis=-1,
    ).reshape(-1, 3)
    positions = radius * np.concatenate([[[0.0, 0.0, 1.0]], ring_points, [[0.0, 0.0, -1.0]]])
    south_pole = len(positions) - 1

    def vertex(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # a: ring from the north pole (0) to the south pole (rings); b: segment, wrapping.
        index = 1 + (a - 1) * segments + b % segments
        return np.where(a == 0, 0, np.where(a == rings, south_pole, index))

    # a runs south and b east, so d/da x d/db points out. In the first and last
    # row two corners of each quad sit on a pole; dropping one leaves the fan triangle.
    a, b = _quad_grid(rings, segments)
    on_pole = (a == 0) | (a == rings)
    u = np.where(on_pole, (b[:, :1] + 0.5) / segments, b / segments)
    v = 1.0 - a / rings
    grid_corners = np.arange(a.size).reshape(a.shape)
    north, body, south = np.split(grid_corners, [segments, len(grid_corners) - segments])
    if triangulate:
        body = body[:, _QUAD_TRIANGLES]
    picked = np.concatenate([north[:, [0, 1, 2]].reshape(-1), body.reshape(-1), south[:, [0, 1, 3]].reshape(-1)])
    quad_count = segments * (rings - 2)
    if triangulate:
        sizes = np.full(2 * segments + 2 * quad_count, 3)
    else:
        sizes = np.concatenate([np.full(segments, 3), np.full(quad_count, 4), np.full(segments, 3)])
    mesh = MeshData(positions, vertex(a, b).reshape(-1)[picked], offsets_from_sizes(sizes))
    _uv_map(mesh, u.reshape(-1)[picked], v.reshape(-1)[picked])
    return mesh


def torus(
    major_segments: int = 48, minor_segments: int = 12, major_radius: float = 1.0, minor_radius: float = 0.25
) -> MeshData:
    """A torus around Z like Blender's: major_segments * minor_segments quads.

    "UVMap" has u along the ring and v around the tube, with a seam in each
    direction (u and v reach 1 on the far side of their seam).
    """
    _check_count("major_segments", major_segments, 3)
    _check_count("minor_segments", minor_segments, 3)
    _check_positive(major_radius=major_radius, minor_radius=minor_radius)
    if minor_radius >= major_radius:
        raise ValueError(f"minor_radius {minor_radius} must be less than major_radius {major_radius}")
    phi = 2.0 * np.pi * np.arange(major_segments) / major_segments
    theta = 2.0 * np.pi * np.arange(minor_segments) / minor_segments
    distance = major_radius + minor_radius * np.cos(theta)
    positions = np.stack(
        [
            np.outer(np.cos(phi), distance),
            np.outer(np.sin(phi), distance),
            np.broadcast_to(minor_radius * np.sin(theta), (major_segments, minor_segments)),
        ],
        axis=-1,
    ).reshape(-1, 3)
    # a runs along the ring, b around the tube (outward on the outer equator: y x z = x).
    a, b = _quad_grid(major_segments, minor_segments)
    mesh = _uniform_mesh(positions, (a % major_segments) * minor_segments + b % minor_segments)
    _uv_map(mesh, a / major_segments, b / minor_segments)
    return mesh


# -- open and compound shapes -----------------------------------------------


def open_grid(nx: int = 4, ny: int = 4, size: float = 2.0) -> MeshData:
    """An open flat `size` x `size` grid of nx * ny quads in the XY plane, normals +Z."""
    _check_count("nx", nx, 1)
    _check_count("ny", ny, 1)
    _check_positive(size=size)
    x, y = np.meshgrid(np.linspace(-0.5, 0.5, nx + 1), np.linspace(-0.5, 0.5, ny + 1), indexing="ij")
    positions = size * np.column_stack([x.reshape(-1), y.reshape(-1), np.zeros(x.size)])
    a, b = _quad_grid(nx, ny)
    return _uniform_mesh(positions, a * (ny + 1) + b)


def flip_faces(mesh: MeshData) -> MeshData:
    """The mesh with every face's winding reversed, keeping each face's first corner
    (as Blender's Flip does); CORNER attributes follow their corners."""
    offsets = mesh.face_offsets.astype(np.int64)
    starts = np.repeat(offsets[:-1], mesh.face_sizes)
    sizes = np.repeat(mesh.face_sizes, mesh.face_sizes)
    local = np.arange(mesh.num_corners) - starts
    source = starts + np.where(local == 0, 0, sizes - local)
    flipped = MeshData(mesh.positions.copy(), mesh.corner_verts[source], offsets.copy())
    for name, attr in mesh.attributes.items():
        data = attr.data[source] if attr.domain == "CORNER" else attr.data.copy()
        # Edges are re-derived from the same undirected pairs, so EDGE rows keep their order.
        flipped.attributes[name] = attr.with_data(data)
    return flipped


def join_meshes(*meshes: MeshData) -> MeshData:
    """One mesh holding all of `meshes` as separate islands, in order.

    All meshes must have the same attributes (name, domain and type).
    """
    if not meshes:
        raise ValueError("join_meshes needs at least one mesh")
    layout = {name: (a.domain, a.data_type) for name, a in meshes[0].attributes.items()}
    for mesh in meshes[1:]:
        other = {name: (a.domain, a.data_type) for name, a in mesh.attributes.items()}
        if other != layout:
            raise ValueError(f"cannot join meshes with different attributes: {layout} and {other}")
    vertex_base = offsets_from_sizes(np.array([m.num_vertices for m in meshes]))
    corner_base = offsets_from_sizes(np.array([m.num_corners for m in meshes]))
    edge_base = offsets_from_sizes(np.array([m.num_edges for m in meshes]))
    joined = MeshData(
        np.concatenate([m.positions for m in meshes]),
        np.concatenate([m.corner_verts + vertex_base[i] for i, m in enumerate(meshes)]),
        np.concatenate([[0]] + [m.face_offsets[1:] + corner_base[i] for i, m in enumerate(meshes)]),
        np.concatenate([m.edges + vertex_base[i] for i, m in enumerate(meshes)]),
        np.concatenate([m.corner_edges + edge_base[i] for i, m in enumerate(meshes)]),
    )
    for name, attr in meshes[0].attributes.items():
        joined.attributes[name] = attr.with_data(np.concatenate([m.attributes[name].data for m in meshes]))
    return joined
