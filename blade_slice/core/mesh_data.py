"""A polygon mesh as numpy arrays in Blender's own layout.

The Blender side fills a `MeshData` with `foreach_get` and writes one back with
`foreach_set`, so every array here has the shape and meaning of the matching
Blender attribute: `positions` is `position`, `corner_verts` is `.corner_vert`,
`face_offsets` is `polygons.loop_start` plus the corner count, `edges` is
`.edge_verts` and `corner_edges` is `.corner_edge`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

DOMAINS = ("POINT", "EDGE", "FACE", "CORNER")

# Blender attribute data types by numpy kind and item width; used when a caller
# does not name the type.
_INFERRED_TYPES = {
    ("f", 1): "FLOAT",
    ("f", 2): "FLOAT2",
    ("f", 3): "FLOAT_VECTOR",
    ("f", 4): "FLOAT_COLOR",
    ("i", 1): "INT",
    ("i", 2): "INT32_2D",
    ("b", 1): "BOOLEAN",
}
_DISCRETE_TYPES = {"INT", "INT8", "INT32_2D", "BOOLEAN", "STRING"}


@dataclass
class Attribute:
    """One named attribute: `data` has one row per element of its `domain`.

    `data_type` is Blender's name for the type (FLOAT, FLOAT2, FLOAT_VECTOR,
    FLOAT_COLOR, BYTE_COLOR, INT, INT8, INT32_2D, BOOLEAN, QUATERNION).
    `is_normal` marks unit vectors that must be renormalized after
    interpolation (custom split normals).
    """

    domain: str
    data: np.ndarray
    data_type: str = ""
    is_normal: bool = False

    def __post_init__(self) -> None:
        if self.domain not in DOMAINS:
            raise ValueError(f"attribute domain {self.domain!r} is not one of {DOMAINS}")
        self.data = np.asarray(self.data)
        if self.data.ndim not in (1, 2):
            raise ValueError(f"attribute data must be 1-D or 2-D, got shape {self.data.shape}")
        if not self.data_type:
            width = 1 if self.data.ndim == 1 else self.data.shape[1]
            key = (self.data.dtype.kind if self.data.dtype.kind != "u" else "i", width)
            try:
                self.data_type = _INFERRED_TYPES[key]
            except KeyError:
                raise ValueError(
                    f"cannot infer a Blender type for data of dtype {self.data.dtype} and shape {self.data.shape}; "
                    "pass data_type"
                ) from None

    @property
    def is_discrete(self) -> bool:
        """Integer and boolean values are picked, not interpolated."""
        return self.data_type in _DISCRETE_TYPES or self.data.dtype.kind in "biu"

    @property
    def is_uv_map(self) -> bool:
        # Blender shows every 2D float corner attribute as a UV map.
        return self.domain == "CORNER" and self.data_type == "FLOAT2"

    def with_data(self, data: np.ndarray) -> "Attribute":
        return Attribute(self.domain, data, self.data_type, self.is_normal)


@dataclass
class MeshData:
    """Vertices, faces, edges and named attributes of one mesh.

    Face i's corners are `corner_verts[face_offsets[i]:face_offsets[i + 1]]`.
    Edges are always explicit: when `edges` is not given they are derived from
    the faces (loose edges can only come in through `edges`).
    """

    positions: np.ndarray
    corner_verts: np.ndarray
    face_offsets: np.ndarray
    edges: np.ndarray | None = None
    corner_edges: np.ndarray | None = None
    attributes: dict[str, Attribute] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions)
        if self.positions.dtype.kind != "f":
            self.positions = self.positions.astype(np.float64)
        self.positions = self.positions.reshape(-1, 3)
        self.corner_verts = np.asarray(self.corner_verts, dtype=np.int32).reshape(-1)
        self.face_offsets = np.asarray(self.face_offsets, dtype=np.int32).reshape(-1)
        if self.face_offsets.size == 0:
            self.face_offsets = np.zeros(1, dtype=np.int32)
        if self.edges is None:
            self._check_topology()
            self.edges, self.corner_edges = derive_edges(self.corner_verts, self.face_offsets)
        else:
            self.edges = np.asarray(self.edges, dtype=np.int32).reshape(-1, 2)
            if self.corner_edges is None:
                raise ValueError("corner_edges must be given together with edges")
            self.corner_edges = np.asarray(self.corner_edges, dtype=np.int32).reshape(-1)

    # -- construction -------------------------------------------------------

    @classmethod
    def from_pydata(
        cls,
        vertices: Iterable[Sequence[float]],
        faces: Iterable[Sequence[int]],
        edges: Iterable[Sequence[int]] = (),
    ) -> "MeshData":
        """Like Blender's `Mesh.from_pydata`; `edges` adds loose edges."""
        positions = np.asarray(list(vertices), dtype=np.float64).reshape(-1, 3)
        face_list = [list(f) for f in faces]
        sizes = np.fromiter((len(f) for f in face_list), dtype=np.int64, count=len(face_list))
        offsets = np.zeros(len(face_list) + 1, dtype=np.int64)
        np.cumsum(sizes, out=offsets[1:])
        corner_verts = np.fromiter((v for f in face_list for v in f), dtype=np.int64, count=int(offsets[-1]))
        mesh = cls(positions, corner_verts, offsets)
        loose = np.asarray(list(edges), dtype=np.int32).reshape(-1, 2)
        if len(loose):
            mesh.add_loose_edges(loose)
        return mesh

    @classmethod
    def empty(cls, like: "MeshData | None" = None) -> "MeshData":
        """A mesh with no elements; with `like`, the same attribute layout."""
        dtype = like.positions.dtype if like is not None else np.float64
        mesh = cls(np.zeros((0, 3), dtype), np.zeros(0, np.int32), np.zeros(1, np.int32),
                   np.zeros((0, 2), np.int32), np.zeros(0, np.int32))
        if like is not None:
            for name, attr in like.attributes.items():
                mesh.attributes[name] = attr.with_data(attr.data[:0])
        return mesh

    def add_loose_edges(self, edges: np.ndarray) -> None:
        """Append edges that belong to no face (attributes on EDGE must be added after)."""
        if any(a.domain == "EDGE" for a in self.attributes.values()):
            raise ValueError("add loose edges before adding EDGE attributes")
        edges = np.asarray(edges, dtype=np.int32).reshape(-1, 2)
        self.edges = np.concatenate([self.edges, edges])

    def add_attribute(self, name: str, domain: str, data, data_type: str = "", is_normal: bool = False) -> Attribute:
        """Add (or replace) a named attribute; its length must match the domain size."""
        attr = Attribute(domain, data, data_type, is_normal)
        expected = self.domain_size(domain)
        if len(attr.data) != expected:
            raise ValueError(
                f"attribute {name!r} on {domain} has {len(attr.data)} values, the mesh has {expected} {domain} elements"
            )
        self.attributes[name] = attr
        return attr

    # -- sizes --------------------------------------------------------------

    @property
    def num_vertices(self) -> int:
        return len(self.positions)

    @property
    def num_edges(self) -> int:
        return len(self.edges)

    @property
    def num_faces(self) -> int:
        return len(self.face_offsets) - 1

    @property
    def num_corners(self) -> int:
        return len(self.corner_verts)

    @property
    def face_sizes(self) -> np.ndarray:
        return np.diff(self.face_offsets)

    def domain_size(self, domain: str) -> int:
        sizes = {"POINT": self.num_vertices, "EDGE": self.num_edges, "FACE": self.num_faces, "CORNER": self.num_corners}
        try:
            return sizes[domain]
        except KeyError:
            raise ValueError(f"attribute domain {domain!r} is not one of {DOMAINS}") from None

    def is_empty(self) -> bool:
        return self.num_vertices == 0

    def faces(self) -> list[list[int]]:
        """Faces as lists of vertex indices (for tests and small meshes)."""
        cv = self.corner_verts.tolist()
        fo = self.face_offsets.tolist()
        return [cv[fo[i]:fo[i + 1]] for i in range(self.num_faces)]

    # -- checks -------------------------------------------------------------

    def validate(self) -> None:
        """Raise ValueError naming the first problem found; cheap enough to run on every slice."""
        if not np.isfinite(self.positions).all():
            bad = int(np.flatnonzero(~np.isfinite(self.positions).all(axis=1))[0])
            raise ValueError(f"vertex {bad} has a NaN or infinite position {self.positions[bad].tolist()}")
        self._check_topology()
        if not _indices_below(self.edges, self.num_vertices):
            raise ValueError(f"an edge uses a vertex index outside 0..{self.num_vertices - 1}")
        if len(self.corner_edges) != self.num_corners:
            raise ValueError(f"corner_edges has {len(self.corner_edges)} values for {self.num_corners} corners")
        if not _indices_below(self.corner_edges, self.num_edges):
            raise ValueError(f"a corner uses an edge index outside 0..{self.num_edges - 1}")
        for name, attr in self.attributes.items():
            expected = self.domain_size(attr.domain)
            if len(attr.data) != expected:
                raise ValueError(
                    f"attribute {name!r} on {attr.domain} has {len(attr.data)} values, "
                    f"the mesh has {expected} {attr.domain} elements"
                )

    def _check_topology(self) -> None:
        fo = self.face_offsets
        if fo[0] != 0 or fo[-1] != self.num_corners:
            raise ValueError(
                f"face_offsets must start at 0 and end at the corner count {self.num_corners}, "
                f"got {int(fo[0])}..{int(fo[-1])}"
            )
        sizes = np.diff(fo)
        if sizes.size and sizes.min() < 3:
            bad = int(np.flatnonzero(sizes < 3)[0])
            raise ValueError(f"face {bad} has {int(sizes[bad])} corners; a face needs at least 3")
        if not _indices_below(self.corner_verts, self.num_vertices):
            bad = int(np.flatnonzero((self.corner_verts < 0) | (self.corner_verts >= self.num_vertices))[0])
            raise ValueError(
                f"corner {bad} uses vertex {int(self.corner_verts[bad])}, outside 0..{self.num_vertices - 1}"
            )


def _indices_below(indices: np.ndarray, count: int) -> bool:
    """All indices in 0..count-1, in one pass: seen as unsigned, a negative index is huge."""
    return indices.size == 0 or int(indices.view(np.uint32).max()) < count


def next_corners(face_offsets: np.ndarray) -> np.ndarray:
    """For each corner, the index of the next corner around its face."""
    n = int(face_offsets[-1])
    nxt = np.arange(1, n + 1, dtype=np.int64)
    if n:
        nxt[face_offsets[1:] - 1] = face_offsets[:-1]
    return nxt


def corners_of_faces(face_offsets: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All corners of the given faces (in order), the position in `faces` each belongs to, and their offsets."""
    sizes = (face_offsets[faces + 1] - face_offsets[faces]).astype(np.int64)
    offsets = np.zeros(len(faces) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    corners = np.repeat(face_offsets[faces].astype(np.int64) - offsets[:-1], sizes) + np.arange(int(offsets[-1]))
    return corners, np.repeat(np.arange(len(faces)), sizes), offsets


def corner_faces(face_offsets: np.ndarray) -> np.ndarray:
    """For each corner, the index of its face."""
    return np.repeat(np.arange(len(face_offsets) - 1, dtype=np.int64), np.diff(face_offsets))


def derive_edges(corner_verts: np.ndarray, face_offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges of the faces, and each corner's edge (to the next corner's vertex)."""
    if len(corner_verts) == 0:
        return np.zeros((0, 2), np.int32), np.zeros(0, np.int32)
    a = corner_verts.astype(np.int64)
    b = a[next_corners(face_offsets)]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys = lo * (int(hi.max()) + 1) + hi
    unique_keys, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    edges = np.stack([lo[first], hi[first]], axis=1).astype(np.int32)
    return edges, inverse.astype(np.int32).reshape(-1)

