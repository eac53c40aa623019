"""Every attribute of the input onto one half, with one carrier per domain.

Each carrier works out once, on the first attribute of its domain, where the half's elements of that
domain come from; then each attribute's values are gathered or blended in the order the elements
were made (`half_mesh`): kept elements, then the cut's new ones, then the caps'. What both halves read
alike (the crossings' values, the values at the crossed faces' pieces) is blended once per cut
(`CutValues`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..mesh.mesh_data import Attribute, MeshData
from .attribute_transfer import blend, defaults
from .cap import CapFaces
from .cap_options import CapOptions, CapProjection
from .half_mesh import HalfSources
from .layout import CutLayout


class CutValues:
    """Attribute values that both halves of one cut take alike, found on the first half that asks: the
    crossings' (every half has every crossing) and those at the elements of the crossed faces' pieces (the
    two pieces of a face share their crossings)."""

    def __init__(self, layout: CutLayout, options: CapOptions):
        self.layout, self.options = layout, options
        self._crossings: dict[str, np.ndarray] = {}
        self._elements: _Elements | None = None
        self._at_elements: dict[str, np.ndarray] = {}
        self._uv_frame: tuple[int, np.ndarray, np.ndarray] | None = None  # a half and its caps' UV axes
        self._projected: tuple[CapFaces, CapProjection] | None = None  # the first half's caps and their UVs

    def cap_uv_frame(self, h: int, cap_normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`CapOptions.uv_frame` of half `h`'s cap normal; the other half's, facing the other way, from it."""
        if self._uv_frame is None:
            self._uv_frame = (h, *self.options.uv_frame(cap_normal))
        first, e1, e2 = self._uv_frame
        return (e1, e2) if h == first else (-e1, e2)

    def cap_uvs(self, h: int, caps: CapFaces, cap_normal: np.ndarray) -> np.ndarray:
        """The cap projection of half `h`'s `caps` (float64). The other half's cap of one face is usually the
        first's turned over, from the same first corner: its UVs are then the first's on the turned frame."""
        if self._projected is not None:
            first, projection = self._projected
            n = len(caps.vertices)
            if caps.count == first.count == 1 and len(first.vertices) == n:
                turned = np.arange(0, -n, -1) % n  # corners 0, n - 1, ..., 1
                if (first.vertices.take(turned) == caps.vertices).all():
                    return projection.turned(turned)
        frame = self.cap_uv_frame(h, cap_normal)
        projection = self.options.uvs(self.layout.extended_positions(caps.vertices), frame)
        if self._projected is None:
            self._projected = (caps, projection)
        return projection.uv

    def at_crossings(self, name: str, attr: Attribute) -> np.ndarray:
        """A point attribute at the crossings, blended along their edges."""
        if name not in self._crossings:
            crossings = self.layout.crossings
            self._crossings[name] = blend(attr, crossings.ends[:, 0], crossings.ends[:, 1], crossings.t)
        return self._crossings[name]

    def at_piece_elements(self, name: str, attr: Attribute) -> np.ndarray:
        """A corner attribute at every element of the cut's pieces (`CutLayout.pieces`), both halves'."""
        if name not in self._at_elements:
            if self._elements is None:
                pieces = self.layout.pieces
                self._elements = elements(self.layout, pieces.corner, pieces.crossing, pieces.face.repeat(pieces.sizes))
            self._at_elements[name] = self._elements.values(attr)
        return self._at_elements[name]


def carry_attributes(
    layout: CutLayout, sources: HalfSources, options: CapOptions, out: MeshData, shared: CutValues
) -> None:
    """Give `out`, half `sources.h` of the cut, every attribute of the input mesh; cap faces get the
    cap material, added as `material_index` when the mesh has none and it is not 0. `shared` holds what
    the cut's halves take alike."""
    carriers: dict[str, _Carrier] = {}
    for name, attr in layout.mesh.attributes.items():
        if attr.domain not in carriers:
            carriers[attr.domain] = _CARRIERS[attr.domain](layout, sources, options, shared)
        out.attributes[name] = attr.with_data(carriers[attr.domain].values(name, attr))
    n_cap = sources.cap_count
    if n_cap and "material_index" not in layout.mesh.attributes and options.material_index:
        material = np.zeros(out.num_faces, dtype=np.int32)
        material[out.num_faces - n_cap :] = options.material_index
        out.add_attribute("material_index", "FACE", material, "INT")


class _Carrier(Protocol):
    def values(self, name: str, attr: Attribute) -> np.ndarray: ...


class _PointCarrier:
    """Kept vertices, then the crossings, blended along their edges."""

    def __init__(self, layout: CutLayout, sources: HalfSources, options: CapOptions, shared: CutValues):
        self.kept, self.shared = sources.vertices, shared

    def values(self, name: str, attr: Attribute) -> np.ndarray:
        return self.kept.joined(attr.data, self.shared.at_crossings(name, attr))


class _EdgeCarrier:
    """Kept edges, then the halves of crossed edges (their edge's values), then chords and new cap edges."""

    def __init__(self, layout: CutLayout, sources: HalfSources, options: CapOptions, shared: CutValues):
        self.kept, self.halves, self.new = sources.edges, sources.crossed_halves, sources.new_edge_count

    def values(self, name: str, attr: Attribute) -> np.ndarray:
        data = attr.data
        return self.kept.joined(data, data.take(self.halves, axis=0), zeros=self.new)


class _FaceCarrier:
    """Whole faces, then the pieces (their face's values), then caps: defaults, with the cap material."""

    def __init__(self, layout: CutLayout, sources: HalfSources, options: CapOptions, shared: CutValues):
        self.faces, self.piece_faces, self.caps = sources.faces, sources.pieces.face, sources.cap_count
        self.material_index = options.material_index

    def values(self, name: str, attr: Attribute) -> np.ndarray:
        data = self.faces.joined(attr.data, attr.data.take(self.piece_faces, axis=0), zeros=self.caps)
        if name == "material_index":
            data[len(data) - self.caps :] = self.material_index
        return data


class _CornerCarrier:
    """Corners of whole faces, then the pieces' (crossings blend the corners of their edge), then caps':
    the cap projection in the UV maps that get it, a point of the side's UVs in the others (each cap face
    collapses onto its first corner's, covering no area), the cap's normal in custom normals, and the side
    face's value at that vertex in everything else."""

    def __init__(self, layout: CutLayout, sources: HalfSources, options: CapOptions, shared: CutValues):
        self.layout, self.options, self.caps, self.shared = layout, options, sources.caps, shared
        self.corners = sources.corners
        self.piece_elements = layout.pieces.elements_of(sources.h)
        self.h, self.cap_normal = sources.h, -sources.h * layout.sides.normal
        self._projected: np.ndarray | None = None  # every UV map gets the same projection
        self._cap: _Elements | None = None  # the cap corners as elements: a projected UV map needs none

    def values(self, name: str, attr: Attribute) -> np.ndarray:
        at_pieces = self.shared.at_piece_elements(name, attr)[self.piece_elements]
        return self.corners.joined(attr.data, at_pieces, self._cap_values(name, attr))

    def _cap_values(self, name: str, attr: Attribute) -> np.ndarray:
        caps = self.caps
        if caps is None:
            return defaults(attr, 0)
        if attr.is_uv_map and name in self.options.uv_maps:
            if self._projected is None:
                self._projected = self.shared.cap_uvs(self.h, caps, self.cap_normal)
            return self._projected.astype(attr.data.dtype)
        if self._cap is None:
            self._cap = elements(self.layout, caps.source_corner, caps.source_crossing)
        cap = self._cap
        if attr.is_uv_map:
            first_corners = caps.offsets[:-1].repeat(caps.offsets[1:] - caps.offsets[:-1])
            return cap.values(attr)[first_corners]
        if attr.is_normal:
            return np.broadcast_to(self.cap_normal, (len(caps.vertices), 3)).astype(attr.data.dtype)
        return cap.values(attr)


def elements(layout: CutLayout, corner: np.ndarray, crossing: np.ndarray, faces: np.ndarray | None = None) -> _Elements:
    """Piece or cap corners as elements of the input's faces, ready to blend; `faces` are the corners' faces,
    when known."""
    c = corner[crossing]
    nxt = layout.ctx.next_corner(c, None if faces is None else faces[crossing])
    dist, corner_verts = layout.sides.distance, layout.mesh.corner_verts
    da, db = dist[corner_verts[c]], dist[corner_verts[nxt]]
    return _Elements(corner, crossing, c, nxt, da / (da - db))


@dataclass(frozen=True)
class _Elements:
    """Piece or cap corners as elements of the input's faces (`face_split`), ready to blend."""

    corner: np.ndarray
    crossing: np.ndarray
    crossing_corner: np.ndarray  # corners whose edge the crossing elements lie on
    next_corner: np.ndarray  # the other corner of that edge
    t: np.ndarray  # where along the edge, from `crossing_corner`

    def values(self, attr: Attribute) -> np.ndarray:
        """Corner attribute values at the elements: crossings blend the two corners of their edge."""
        values = attr.data.take(self.corner, axis=0)
        if len(self.crossing_corner):
            values[self.crossing] = blend(attr, self.crossing_corner, self.next_corner, self.t)
        return values


_CARRIERS: dict[str, Callable[[CutLayout, HalfSources, CapOptions, CutValues], _Carrier]] = {
    "POINT": _PointCarrier,
    "EDGE": _EdgeCarrier,
    "FACE": _FaceCarrier,
    "CORNER": _CornerCarrier,
}
