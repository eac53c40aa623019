"""A polygon mesh as numpy arrays in Blender's own layout.

The Blender side fills a `MeshData` with `foreach_get` and writes one back with
`foreach_set`, so every array here has the shape and meaning of the matching
Blender attribute: `positions` is `position`, `corner_verts` is `.corner_vert`,
`face_offsets` is `polygons.loop_start` plus the corner count, `edges` is
`.edge_verts` and `corner_edges` is `.corner_edge`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import InitVar, dataclass, field
from typing import TypeGuard

import numpy as np
from numpy.typing import ArrayLike

from .ragged import corners_of_faces, next_corners, offsets_from_sizes, pair_keys, pairs_of_keys

DOMAINS = ("POINT", "EDGE", "FACE", "CORNER")
_COMPARED_STEPS = 4  # faces of up to 8 corners compare corners k steps apart; larger ones sort theirs
_CORNER_BLOCK = 3 << 13  # corners whose edges are checked at once: whole triangles
_EDGE_BLOCK = 1 << 14  # edges ordered and keyed at once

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
# Blender's limit on material slots (MAXMAT), so the largest material index is one less.
MAX_MATERIALS = 32767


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

    def with_data(self, data: np.ndarray) -> Attribute:
        return Attribute(self.domain, data, self.data_type, self.is_normal)


@dataclass
class MeshData:
    """Vertices, faces, edges and named attributes of one mesh.

    Face i's corners are `corner_verts[face_offsets[i]:face_offsets[i + 1]]`.
    Edges are always explicit: when `edges` is not given they are derived from
    the faces (loose edges can only come in through `edges`).

    Indices of any integer type, or whole floats, become int32; anything else
    is refused with a ValueError, as are indices out of range and edges that
    do not match the faces. `trusted=True` says the arrays are the core's own
    results, valid by construction: they are then not checked again (the
    edges' match costs about a tenth of a cut).
    """

    positions: np.ndarray
    corner_verts: np.ndarray
    face_offsets: np.ndarray
    # None asks __post_init__ to derive them from the faces: after it, both are always arrays.
    edges: np.ndarray = None  # type: ignore[assignment]
    corner_edges: np.ndarray = None  # type: ignore[assignment]
    attributes: dict[str, Attribute] = field(default_factory=dict)
    trusted: InitVar[bool] = False

    def __post_init__(self, trusted: bool) -> None:
        self.positions = _as_positions(self.positions)
        if trusted:
            self.corner_verts, self.face_offsets, self.edges, self.corner_edges = (
                np.asarray(a, np.int32) for a in (self.corner_verts, self.face_offsets, self.edges, self.corner_edges)
            )
            return
        self.corner_verts = _as_indices(self.corner_verts, "corner_verts", self.num_vertices, "corner", "vertex")
        offsets = np.asarray(self.face_offsets).reshape(-1)
        self.face_offsets = _as_indices(offsets if offsets.size else [0], "face_offsets", self.num_corners + 1)
        self._check_faces()
        if self.edges is None:
            if self.corner_edges is not None:
                raise ValueError("corner_edges must be given together with edges")
            self._check_distinct_corners(self._following_verts())
            self.edges, self.corner_edges = derive_edges(self.corner_verts, self.face_offsets)
            return
        if self.corner_edges is None:
            raise ValueError("corner_edges must be given together with edges")
        self.edges = _as_indices(_rows(self.edges, 2, "edges"), "edges", self.num_vertices, "edge", "vertex")
        self.corner_edges = _as_indices(self.corner_edges, "corner_edges", self.num_edges, "corner", "edge")
        self._check_corner_count()
        try:
            self._check_topology_at_once()
        except ValueError:
            # The checks one by one, which name the first problem in their order; the error above only if
            # they find none (they refuse whatever the joined checks refuse).
            following_verts = self._following_verts()
            self._check_distinct_corners(following_verts)
            self.check_edges_match_faces(following_verts)
            raise

    # -- construction -------------------------------------------------------

    @classmethod
    def from_pydata(
        cls,
        vertices: Iterable[Sequence[float]],
        faces: Iterable[Sequence[int]],
        edges: Iterable[Sequence[int]] = (),
    ) -> MeshData:
        """Like Blender's `Mesh.from_pydata`; `edges` adds loose edges (one that a face has is not added again)."""
        positions = np.asarray(list(vertices), dtype=np.float64)
        face_list = [list(f) for f in faces]
        offsets = offsets_from_sizes([len(f) for f in face_list])
        # No dtype here: MeshData refuses a float or too large index instead of casting it.
        mesh = cls(positions, np.asarray([v for f in face_list for v in f]), offsets)
        loose = _as_indices(_rows(list(edges), 2, "edges"), "edges", mesh.num_vertices, "edge", "vertex")
        if len(loose):
            count, faces_edges = mesh.num_vertices, mesh.edges
            keys = pair_keys(loose[:, 0], loose[:, 1], count)
            first = np.sort(np.unique(keys, return_index=True)[1])
            known = pair_keys(faces_edges[:, 0], faces_edges[:, 1], count)
            mesh.add_loose_edges(loose[first[~np.isin(keys[first], known)]])
        return mesh

    @classmethod
    def empty(cls, like: MeshData | None = None) -> MeshData:
        """A mesh with no elements; with `like`, the same attribute layout."""
        dtype = like.positions.dtype if like is not None else np.float64
        mesh = cls(
            np.zeros((0, 3), dtype),
            np.zeros(0, np.int32),
            np.zeros(1, np.int32),
            np.zeros((0, 2), np.int32),
            np.zeros(0, np.int32),
            trusted=True,  # nothing to check
        )
        if like is not None:
            for name, attr in like.attributes.items():
                mesh.attributes[name] = attr.with_data(attr.data[:0])
        return mesh

    def moved(self, positions: np.ndarray) -> MeshData:
        """This mesh at other `positions` (one per vertex), its topology and attributes shared and not checked
        again: moving a valid mesh changes no index. Built directly: `dataclasses.replace` looks up the fields on
        every call."""
        topology = (self.corner_verts, self.face_offsets, self.edges, self.corner_edges)
        return MeshData(positions, *topology, self.attributes, trusted=True)

    def add_loose_edges(self, edges: np.ndarray) -> None:
        """Append edges that belong to no face (attributes on EDGE must be added after)."""
        if any(a.domain == "EDGE" for a in self.attributes.values()):
            raise ValueError("add loose edges before adding EDGE attributes")
        edges = _as_indices(_rows(edges, 2, "edges"), "edges", self.num_vertices, "loose edge", "vertex")
        joined = np.concatenate([self.edges, edges])
        _check_distinct_edges(joined, self.num_vertices, _ordered_ends(joined, self.num_vertices))
        self.edges = joined

    def add_attribute(
        self, name: str, domain: str, data: ArrayLike, data_type: str = "", is_normal: bool = False
    ) -> Attribute:
        """Add (or replace) a named attribute; its length must match the domain size."""
        attr = Attribute(domain, np.asarray(data), data_type, is_normal)
        self._check_attribute(name, attr)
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
        return self.face_offsets[1:] - self.face_offsets[:-1]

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
        return [cv[fo[i] : fo[i + 1]] for i in range(self.num_faces)]

    # -- checks -------------------------------------------------------------

    def validate(self) -> None:
        """Raise ValueError naming the first problem found; cheap enough to run on every slice.

        Checks the arrays' types and shapes, that positions are finite, every
        index in range, the face offsets and the attributes. Whether the edges
        match the faces is checked when the mesh is built, as it costs about a
        tenth of a cut (`check_edges_match_faces` checks it again).
        """
        check_positions(self.positions)
        for name, shape in (
            ("corner_verts", (-1,)),
            ("face_offsets", (-1,)),
            ("edges", (-1, 2)),
            ("corner_edges", (-1,)),
        ):
            _check_index_array(getattr(self, name), name, shape)
        self._check_faces()
        _check_range(self.corner_verts, self.num_vertices, "corner", "vertex")
        _check_range(self.edges, self.num_vertices, "edge", "vertex")
        self._check_corner_count()
        _check_range(self.corner_edges, self.num_edges, "corner", "edge")
        for name, attr in self.attributes.items():
            self._check_attribute(name, attr)

    def check_edges_match_faces(self, following_verts: np.ndarray | None = None) -> None:
        """Raise ValueError unless each corner's edge joins its vertex to the next corner's.

        Edges that no corner uses are loose edges. Two edges joining the same
        vertices, or an edge from a vertex to itself, are refused too (Blender's
        `Mesh.validate` would merge or drop them and renumber the rest).
        `following_verts`, each corner's next corner's vertex, saves a gather when known.
        """
        ordered = _ordered_ends(self.edges, self.num_vertices)
        if self.num_corners and not self._corner_edges_match(ordered[0]):
            self._refuse_corner_edge(self._following_verts() if following_verts is None else following_verts)
        _check_distinct_edges(self.edges, self.num_vertices, ordered)

    def _check_topology_at_once(self) -> None:
        """Raise ValueError if a face repeats a vertex, a corner's edge does not join its vertex to the next
        corner's, or two edges join the same vertices or one a vertex to itself; the message names a problem,
        not always the first one. Once `check_edges_match_faces` passes (each corner's edge is its pair, no edge
        a self-loop), no corner repeats the next one's vertex: only faces of 4 corners or more compare corners
        further apart."""
        self.check_edges_match_faces()
        if 3 * self.num_faces != self.num_corners and self._repeats_apart():  # some face has more than 3 corners
            raise ValueError("a face uses a vertex twice")

    def _corner_edges_match(self, ends: np.ndarray) -> bool:
        """Whether each corner's edge has as lower and higher vertex (`ends`, `_ordered_ends`) those of the corner
        and the next one, both packed in an int64: one gather per corner, in blocks of corners whose pairs,
        indices and gathered edges stay in the cache; a triangle mesh's next corners are found in each block."""
        start = self.corner_verts  # indices checked when built
        triangles = 3 * self.num_faces == self.num_corners
        following = None if triangles else self._following_verts()
        packed_ends = _packed(ends)
        size = min(len(start), _CORNER_BLOCK)
        corner, end_buffer = np.empty((size, 2), np.int32), np.empty(size, np.int32)
        gathered, same = np.empty(size, np.int64), np.empty(size, bool)
        for first in range(0, len(start), _CORNER_BLOCK):
            block = slice(first, first + _CORNER_BLOCK)
            starts = start[block]
            count = len(starts)
            if following is None:  # blocks start at a triangle's first corner
                end = end_buffer[:count]
                end[:-1] = starts[1:]
                end[2::3] = starts[::3]
            else:
                end = following[block]
            pairs = corner[:count]
            np.minimum(starts, end, out=pairs[:, 0])
            np.maximum(starts, end, out=pairs[:, 1])
            # The indices are in range: mode "wrap" changes none, and takes int32 indices and an `out` at half the
            # cost of the default mode, which converts the indices to intp or copies into `out` through a buffer.
            packed_ends.take(self.corner_edges[block], out=gathered[:count], mode="wrap")
            if not np.equal(gathered[:count], _packed(pairs), out=same[:count]).all():
                return False
        return True

    def _following_verts(self) -> np.ndarray:
        """Each corner's next corner's vertex (the face offsets checked): one shifted copy, then each face's last
        corner (of triangles, every third), with no index per corner."""
        corner_verts, offsets = self.corner_verts, self.face_offsets
        following = np.empty_like(corner_verts)
        following[:-1] = corner_verts[1:]
        if 3 * self.num_faces == self.num_corners:  # no face has fewer than 3 corners: all are triangles
            following[2::3] = corner_verts[::3]
        else:
            # intp indices: numpy casts int32 ones through a buffer on every fancy index (21 -> 9 us a prop's read)
            starts = offsets.astype(np.intp)
            following[starts[1:] - 1] = corner_verts[starts[:-1]]
        return following

    def _refuse_corner_edge(self, end: np.ndarray) -> None:
        """Name the first corner whose edge does not join its vertex to the next corner's (`end`)."""
        start = self.corner_verts
        ends = self.edges.take(self.corner_edges, axis=0)
        a, b = ends[:, 0], ends[:, 1]
        match = ((a == start) & (b == end)) | ((a == end) & (b == start))
        bad = int(np.flatnonzero(~match)[0])
        face = int(np.searchsorted(self.face_offsets, bad, side="right")) - 1
        raise ValueError(
            f"edges do not match the faces: corner {bad} of face {face} goes from vertex {int(start[bad])} to "
            f"{int(end[bad])}, but its edge {int(self.corner_edges[bad])} joins {int(a[bad])} and {int(b[bad])}"
        )

    def _check_faces(self) -> None:
        fo = self.face_offsets
        if fo[0] != 0 or fo[-1] != self.num_corners:
            raise ValueError(
                f"face_offsets must start at 0 and end at the corner count {self.num_corners}, "
                f"got {int(fo[0])}..{int(fo[-1])}"
            )
        sizes = self.face_sizes  # np.diff makes the same subtraction with 3 us of Python around it
        if sizes.size and sizes.min() < 3:
            bad = int(np.flatnonzero(sizes < 3)[0])
            raise ValueError(f"face {bad} has {int(sizes[bad])} corners; a face needs at least 3")

    def _check_distinct_corners(self, following_verts: np.ndarray) -> None:
        """No face uses a vertex twice (Blender's `Mesh.validate` would delete it).

        Two corners of a face of n corners are at most n // 2 steps apart around it, so for small faces step k
        compares each corner with the one k ahead, in the faces of at least 2k corners: one pass over the
        corners for triangles, two for quads. The few large faces (caps) sort their corners instead.
        """
        sizes = self.face_sizes
        large = sizes > 2 * _COMPARED_STEPS
        repeated = np.flatnonzero(self.corner_verts == following_verts)  # one step, every corner
        if repeated.size:
            self._refuse_repeated_corner(int(repeated[0]))
        most = int(sizes.max(initial=0))
        if most >= 4:  # triangle meshes never need the sizes per corner
            following = next_corners(self.face_offsets)
            corner_sizes = np.repeat(sizes, sizes)
            corners = np.flatnonzero(corner_sizes >= 4)
            ahead = following[following[corners]]
            for steps in range(2, min(most // 2, _COMPARED_STEPS) + 1):
                if steps > 2:
                    kept = corner_sizes[corners] >= 2 * steps
                    corners, ahead = corners[kept], following[ahead[kept]]
                repeated = np.flatnonzero(self.corner_verts[corners] == self.corner_verts[ahead])
                if repeated.size:
                    self._refuse_repeated_corner(int(corners[repeated[0]]))
        repeat = self._repeat_in_large_faces(large)
        if repeat is not None:
            self._refuse_repeated_corner(repeat)

    def _repeat_in_large_faces(self, large: np.ndarray) -> int | None:
        """A corner of a face marked in `large` whose vertex an earlier corner of the face uses, or None."""
        if not large.any():
            return None
        big_corners, face_of, _ = corners_of_faces(self.face_offsets, np.flatnonzero(large))
        keys = face_of * self.num_vertices + self.corner_verts[big_corners]
        order = np.argsort(keys, kind="stable")
        repeated = np.flatnonzero(keys[order][1:] == keys[order][:-1])
        return int(big_corners[order[repeated[0] + 1]]) if repeated.size else None

    def _repeats_apart(self) -> bool:
        """Whether a face uses a vertex at two corners that are not next to each other: faces of up to 8
        corners as a (size, faces) block for each size, its rows compared, larger ones sorted."""
        sizes = self.face_sizes
        most = int(sizes.max(initial=0))
        for size in range(4, min(most, 2 * _COMPARED_STEPS) + 1):
            starts = self.face_offsets[:-1][sizes == size]
            if not starts.size:
                continue
            # Row k holds each face's corner k: the rows compared are contiguous, where (faces, size) columns
            # took numpy's strided loops (80 against 25 us for 1,216 quads). The indices are in range: mode
            # "wrap" takes them as int32, with no conversion.
            corners = self.corner_verts.take(np.arange(size, dtype=np.int32)[:, None] + starts, mode="wrap")
            for apart in range(2, size - 1):  # 1 and size - 1 apart are next to each other
                if np.equal(corners[:-apart], corners[apart:]).any():
                    return True
        return most > 2 * _COMPARED_STEPS and self._repeat_in_large_faces(sizes > 2 * _COMPARED_STEPS) is not None

    def _refuse_repeated_corner(self, corner: int) -> None:
        face = int(np.searchsorted(self.face_offsets, corner, side="right")) - 1
        vertex = int(self.corner_verts[corner])
        raise ValueError(f"face {face} uses vertex {vertex} twice; a face's corners are distinct")

    def _check_corner_count(self) -> None:
        if len(self.corner_edges) != self.num_corners:
            raise ValueError(f"corner_edges has {len(self.corner_edges)} values for {self.num_corners} corners")

    def _check_attribute(self, name: str, attr: Attribute) -> None:
        expected = self.domain_size(attr.domain)
        if len(attr.data) != expected:
            raise ValueError(
                f"attribute {name!r} on {attr.domain} has {len(attr.data)} values, "
                f"the mesh has {expected} {attr.domain} elements"
            )
        if name == "material_index" and len(attr.data) and not 0 <= attr.data.min() <= attr.data.max() < MAX_MATERIALS:
            bad = int(np.flatnonzero((attr.data < 0) | (attr.data >= MAX_MATERIALS))[0])
            raise ValueError(f"face {bad} has material_index {attr.data[bad]}, outside 0..{MAX_MATERIALS - 1}")


def check_material_index(value: object, name: str = "cap_material_index") -> int:
    """`value` as a material index Blender can hold, or ValueError naming `name`."""
    if not _is_real(value) or not (0 <= value < MAX_MATERIALS and value == int(value)):
        raise ValueError(f"{name} must be a whole number from 0 to {MAX_MATERIALS - 1}, got {value!r}")
    return int(value)


def check_tolerance(value: object) -> float:
    """The snapping tolerance, a fraction of the mesh's size, as a float; ValueError unless in 0..1."""
    if not _is_real(value) or not 0.0 <= value < 1.0:  # NaN fails too
        raise ValueError(f"tolerance must be a fraction of the mesh's size, from 0 up to 1, got {value!r}")
    return float(value)


def _is_real(value: object) -> TypeGuard[int | float | np.integer | np.floating]:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _rows(values: ArrayLike, width: int, name: str) -> np.ndarray:
    """`values` as rows of `width` numbers; a flat array of a multiple of `width` is taken too."""
    array = np.asarray(values)
    if array.size == 0:
        return array.reshape(0, width)
    if (array.ndim == 2 and array.shape[1] == width) or (array.ndim == 1 and array.size % width == 0):
        return array.reshape(-1, width)
    raise ValueError(f"{name} must have {width} numbers per row, got an array of shape {array.shape}")


def _as_positions(values: ArrayLike) -> np.ndarray:
    array = _rows(values, 3, "positions")
    if array.dtype.kind not in "iuf":
        raise ValueError(f"positions must be numbers, got {_describe(array)}")
    # Blender's own float32, or float64; anything else becomes float64.
    return array if array.dtype in (np.float32, np.float64) else array.astype(np.float64)


def check_positions(positions: object) -> None:
    """Raise ValueError unless `positions` is a (V, 3) float32 or float64 array of finite numbers."""
    if not isinstance(positions, np.ndarray) or positions.dtype not in (np.float32, np.float64):
        raise ValueError(f"positions must be a float32 or float64 array, got {_describe(positions)}")
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"positions must have shape (V, 3), got {positions.shape}")
    # min and max pass NaN and infinity on, and cost less than isfinite over the whole array.
    if positions.size and not np.isfinite([positions.min(), positions.max()]).all():
        bad = int(np.flatnonzero(~np.isfinite(positions).all(axis=1))[0])
        raise ValueError(f"vertex {bad} has a NaN or infinite position {positions[bad].tolist()}")


def _as_indices(values: ArrayLike, name: str, count: int, element: str = "", target: str = "") -> np.ndarray:
    """`values` as int32 indices in 0..count-1, flat or in rows as given.

    Any integer type is taken, and floats that are whole numbers: no value is
    cast that a cast would change (no wrapping, no truncation). `element` and
    `target` name the indices in the message ("corner 5 uses vertex 9").
    """
    array = np.asarray(values)
    if array.ndim != 2:
        array = array.reshape(-1)
    kind = array.dtype.kind
    if kind == "f":
        flat = array.reshape(-1)
        whole = np.isfinite(flat) & (flat == np.floor(flat))
        if not whole.all():
            bad = int(np.flatnonzero(~whole)[0])
            raise ValueError(f"{name} must hold whole numbers, but value {bad} is {float(flat[bad])!r}")
    elif kind not in "iu":
        raise ValueError(f"{name} must be integer indices, got {_describe(array)}")
    if element:
        _check_range(array, count, element, target)
    elif array.size and not 0 <= array.min() <= array.max() < count:
        raise ValueError(f"{name} must lie in 0..{count - 1}, got values from {array.min()} to {array.max()}")
    return array if array.dtype == np.int32 else array.astype(np.int32)


def _check_index_array(array: object, name: str, shape: tuple[int, ...]) -> None:
    if not isinstance(array, np.ndarray) or array.dtype != np.int32:
        raise ValueError(
            f"{name} must be an int32 array (a new MeshData converts other integer types), got {_describe(array)}"
        )
    if array.ndim != len(shape) or array.shape[1:] != shape[1:]:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}".replace("-1", "N"))


def _check_range(indices: np.ndarray, count: int, element: str, target: str) -> None:
    """Raise unless every index is in 0..count-1, naming the first that is not ("edge 2 uses vertex 99")."""
    if indices.size == 0:
        return
    if indices.dtype == np.int32:
        inside = int(indices.view(np.uint32).max()) < count  # seen as unsigned, a negative index is huge
    else:
        inside = 0 <= indices.min() and indices.max() < count
    if inside:
        return
    flat = indices.reshape(-1)
    bad = int(np.flatnonzero((flat < 0) | (flat >= count))[0])
    row = bad // indices.shape[1] if indices.ndim == 2 else bad
    where = f"outside 0..{count - 1}" if count else f"but the mesh has no {target}"
    raise ValueError(f"{element} {row} uses {target} {int(flat[bad])}, {where}")


def _describe(value: object) -> str:
    return f"an array of {value.dtype}" if isinstance(value, np.ndarray) else f"a {type(value).__name__}"


def _ordered_ends(edges: np.ndarray, vertex_count: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """Each edge's lower and higher vertex ((E, 2) int32), its key `lower * vertex_count + higher` wrapped to 32
    bits (equal pairs, equal keys) and whether an edge joins a vertex to itself, in one pass over blocks of
    edges that stay in the cache."""
    ends, keys = np.empty((len(edges), 2), np.int32), np.empty(len(edges), np.uint32)
    unsigned, same = ends.view(np.uint32), np.empty(min(len(edges), _EDGE_BLOCK), bool)
    loop = False
    for first in range(0, len(edges), _EDGE_BLOCK):
        block = slice(first, first + _EDGE_BLOCK)
        lower, higher = ends[block, 0], ends[block, 1]
        np.minimum(edges[block, 0], edges[block, 1], out=lower)
        np.maximum(edges[block, 0], edges[block, 1], out=higher)
        loop = loop or bool(np.equal(lower, higher, out=same[: len(lower)]).any())
        np.multiply(unsigned[block, 0], np.uint32(vertex_count), out=keys[block])
        np.add(keys[block], unsigned[block, 1], out=keys[block])
    return ends, keys, loop


def _packed(pairs: np.ndarray) -> np.ndarray:
    """(N, 2) non-negative int32 pairs as one int64 each (a view): equal pairs, equal keys."""
    return pairs.view(np.int64).reshape(-1)


def _check_distinct_edges(edges: np.ndarray, vertex_count: int, ordered: tuple[np.ndarray, np.ndarray, bool]) -> None:
    """No edge from a vertex to itself, and no two edges joining the same two vertices (`ordered`: the edges'
    `_ordered_ends`, whose keys this sorts in place; every vertex below `vertex_count`)."""
    ends, ordered_keys, loop = ordered
    if loop:
        first_loop = int(np.flatnonzero(ends[:, 0] == ends[:, 1])[0])
        raise ValueError(f"edge {first_loop} joins vertex {int(edges[first_loop, 0])} to itself")
    # lower * count + higher, wrapped to 32 bits: equal pairs have equal keys, and numpy sorts 32-bit keys in
    # about half the time of 64-bit ones. A key that repeats is a repeated pair or, with more than 2**16
    # vertices, a wrap (a few in a subdivided mesh, whose new vertices are numbered far from their neighbours):
    # the edges whose key's low 16 bits are a repeated key's (those, and a few others) are told apart by their
    # exact 64-bit keys.
    ordered_keys.sort()  # half the time of an argsort; which edges they are is looked up only on a repeat
    if not np.equal(ordered_keys[1:], ordered_keys[:-1]).any():
        return
    repeats = ordered_keys[1:][ordered_keys[1:] == ordered_keys[:-1]]
    wrapped = _ordered_ends(edges, vertex_count)[1]
    low_bits = np.zeros(1 << 16, dtype=bool)  # a table read in the cache, whatever the number of repeats
    low_bits[repeats & np.uint32(0xFFFF)] = True
    suspects = np.flatnonzero(low_bits[wrapped & np.uint32(0xFFFF)])
    keys = _packed(ends)[suspects]
    local = np.argsort(keys, kind="stable")
    repeated = np.flatnonzero(keys[local][1:] == keys[local][:-1])
    if not repeated.size:
        return
    first, second = sorted(suspects[local[repeated[0] : repeated[0] + 2]].tolist())
    raise ValueError(
        f"edges {first} and {second} both join vertices {int(edges[first, 0])} and {int(edges[first, 1])}; "
        "each pair of vertices has at most one edge"
    )


def derive_edges(corner_verts: np.ndarray, face_offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges of the faces, and each corner's edge (to the next corner's vertex)."""
    if len(corner_verts) == 0:
        return np.zeros((0, 2), np.int32), np.zeros(0, np.int32)
    a = corner_verts.astype(np.int64)
    b = a[next_corners(face_offsets)]
    span = int(max(a.max(), b.max())) + 1
    unique_keys, inverse = np.unique(pair_keys(a, b, span), return_inverse=True)
    edges = pairs_of_keys(unique_keys, span).astype(np.int32)
    return edges, inverse.astype(np.int32).reshape(-1)
