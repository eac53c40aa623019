"""Split a mesh by a plane into two welded, capped halves that keep every attribute.

The work scales with what the plane touches: vertices, edges and faces are
classified in a few array passes, faces wholly on one side are copied in bulk,
and only the crossed faces and the cut's edges get individual attention.

The cut goes in steps, each in its own module: which side each vertex lies on (`plane_sides`); crossed
non-planar faces fanned (`nonplanar`); how the cut divides the mesh (`layout`, numbering what it makes as
`extended_ids` says); then for each half its caps (`cap`), its geometry (`half_mesh`) and its
attributes (`attribute_carriers`).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..mesh.mesh_data import MeshData, check_material_index, check_tolerance
from ..mesh.ragged import leading_triangles
from ..mesh.transforms import at_unit_scale, determinant, inverse3
from .attribute_carriers import CutValues, carry_attributes
from .cap import CapFaces, build_caps
from .cap_options import CAP_UV_MODES, CapOptions, projected_uv_maps
from .cap_options import IDENTITY as _IDENTITY
from .half_mesh import build_half
from .layout import CutLayout, lay_out
from .nonplanar import Fans, faces_to_fan, fanned
from .plane_input import nearest_plane_point, positive_number, real_array, unit_normal
from .plane_sides import PlaneSides

KEEP_MODES = ("BOTH", "UPPER")


@dataclass
class SliceResult:
    """The two halves of a cut and what a caller needs to report about it.

    `upper` lies on the side the plane normal points to. When the plane misses
    the mesh, one half is the input mesh itself and the other is empty.
    Cap faces and the cut's boundary edges are given as indices into each half.
    """

    upper: MeshData
    lower: MeshData
    upper_cap_faces: np.ndarray
    lower_cap_faces: np.ndarray
    upper_cap_edges: np.ndarray
    lower_cap_edges: np.ndarray
    crossings: int = 0  # mesh edges the plane crossed
    cap_loops: int = 0  # closed loops of the cut that were capped (per half)
    open_chains: int = 0  # outlines left open and uncapped, in the half that has more of them
    upper_open_chains: int = 0  # outlines of the cut on each half that close into no loop (an open mesh)
    lower_open_chains: int = 0

    lower_built: bool = True  # False when the cut was asked for the upper half alone (`keep="UPPER"`)
    # The input faces the half keeps whole (intp, ascending): they are, in order, the half's first faces (its
    # pieces of crossed faces and its caps follow), so a sum over faces (volume, moments) can gather the input's
    # per-face values. The index the half was gathered by, so no fresh memory. None when the cut fanned crossed
    # non-planar faces first (`nonplanar`): the halves' faces are then the fanned mesh's.
    upper_kept_faces: np.ndarray | None = None
    lower_kept_faces: np.ndarray | None = None

    @property
    def missed(self) -> bool:
        return self.upper.is_empty() or (self.lower_built and self.lower.is_empty())


def slice_mesh(
    mesh: MeshData,
    plane_point: ArrayLike,
    plane_normal: ArrayLike,
    *,
    cap: bool = True,
    cap_material_index: int = 0,
    cap_uv: str = "BOUNDS",
    cap_uv_size: float = 1.0,
    uv_matrix: ArrayLike | None = None,
    tolerance: float = 1e-6,
    cap_uv_maps: Iterable[str] | None = None,
    keep: str = "BOTH",
    checked: bool = False,
    planar: bool = False,
) -> SliceResult:
    """Split `mesh` by the plane through `plane_point` with normal `plane_normal`.

    The plane's point is first moved along the plane to the point nearest the
    mesh's centre, so a point given far along the plane cuts as precisely.

    Options:
    - `cap`: seal each half with faces on the plane.
    - `cap_material_index`: the `material_index` of cap faces.
    - `cap_uv`: `'BOUNDS'` scales the cap's bounding box into 0..1, its longer
      side filling it and its aspect ratio kept; `'WORLD'` gives `cap_uv_size`
      world units (mesh units without `uv_matrix`) per UV unit, so texel density
      matches across fragments of any size.
    - `cap_uv_maps`: the UV maps that get the cap projection (default: all).
      In the others each cap face is collapsed onto the UV of the side face at
      its first corner, so it covers no area and overlaps no island (a lightmap
      stays free of overlaps).
    - `uv_matrix`: a 4x4 mesh-to-world matrix; cap UVs are then projected in
      world space (the object's `matrix_world`), so fragments of one object, and
      of its fragments, share one projection and one texel density.
    - `keep`: `'UPPER'` builds the upper half alone (a Voronoi cell keeps one
      side of each cut): the lower half is then an empty mesh and
      `lower_built` is False; a miss still gives the mesh as one half.
    - `tolerance`: vertices closer to the plane than this fraction of the
      mesh's size count as on the plane and belong to both halves. Copies of
      a vertex (equal up to float32 rounding) are one point of the cap's
      outline, and so are crossings of copies of an edge (a mesh split at
      seams caps as its welded copy does).
    - `checked`: `mesh` is known valid and is not checked again: it passed
      `MeshData.validate`, or it is a half of a cut of such a mesh. A chain of
      cuts (fracture) checks its mesh once.
    - `planar`: every face is known flat, so none is fanned first
      (`nonplanar`): a chain of cuts of a triangle mesh, whose larger faces are
      pieces of triangles and caps, both lying in a plane.
    """
    if not checked:
        mesh.validate()
    point = real_array(plane_point, "plane_point", (3,), "3 finite numbers")
    normal = unit_normal(plane_normal)
    if not isinstance(cap_uv, str) or cap_uv not in CAP_UV_MODES:
        raise ValueError(f"cap_uv must be one of {CAP_UV_MODES}, got {cap_uv!r}")
    uv_size = positive_number(cap_uv_size, "cap_uv_size")
    what = "an invertible 4x4 matrix"
    matrix = _IDENTITY if uv_matrix is None else real_array(uv_matrix, "uv_matrix", (4, 4), what)
    if matrix is not _IDENTITY and abs(determinant(matrix[:3, :3])) < 1e-30:
        raise ValueError(f"uv_matrix must be {what}")
    if keep not in KEEP_MODES:
        raise ValueError(f"keep must be one of {KEEP_MODES}, got {keep!r}")
    return _slice_at_unit_scale(
        mesh,
        nearest_plane_point(mesh.positions, point, normal),
        normal,
        cap=cap,
        cap_material_index=cap_material_index,
        cap_uv=cap_uv,
        cap_uv_size=uv_size,
        uv_matrix=matrix,
        tolerance=tolerance,
        cap_uv_maps=cap_uv_maps,
        both=keep == "BOTH",
        planar=planar,
    )


@at_unit_scale  # a mesh far from unit size is cut at unit size, exactly
def _slice_at_unit_scale(
    mesh: MeshData,
    point: np.ndarray,
    normal: np.ndarray,
    *,
    cap: bool,
    cap_material_index: int,
    cap_uv: str,
    cap_uv_size: float,
    uv_matrix: np.ndarray,
    tolerance: float,
    cap_uv_maps: Iterable[str] | None,
    both: bool,
    planar: bool,
) -> SliceResult:
    """`slice_mesh` of checked arguments: a unit plane normal, a point near the mesh, a 4x4 `uv_matrix`."""
    tolerance = check_tolerance(tolerance)
    uv_maps = projected_uv_maps(mesh, cap_uv_maps)
    key = (cap, cap_material_index, cap_uv, float(cap_uv_size), uv_maps)
    if uv_matrix is _IDENTITY and _hashable(key):  # a chain of cuts makes the same options every cut
        options = _unit_cap_options(*key)
    else:
        options = _cap_options(*key[:4], uv_matrix, uv_maps)
    return _cut(mesh, PlaneSides.of(mesh.positions, point, normal, tolerance), options, both, planar)


def _cap_options(
    cap: bool, material_index: int, uv_mode: str, uv_size: float, uv_matrix: np.ndarray, uv_maps: frozenset[str]
) -> CapOptions:
    # Normals go to world space by the inverse transpose.
    return CapOptions(
        cap,
        check_material_index(material_index),
        uv_mode,
        uv_size,
        uv_matrix,
        inverse3(uv_matrix[:3, :3]).T,  # written out: LAPACK wakes its thread pool
        uv_maps,
    )


@functools.lru_cache(maxsize=16, typed=True)  # typed: a material index True is refused, 1 is not
def _unit_cap_options(
    cap: bool, material_index: int, uv_mode: str, uv_size: float, uv_maps: frozenset[str]
) -> CapOptions:
    """`_cap_options` without a `uv_matrix` (read only, shared by every cut that gives none)."""
    options = _cap_options(cap, material_index, uv_mode, uv_size, _IDENTITY, uv_maps)
    options.uv_normal_matrix.flags.writeable = False
    return options


def _hashable(key: tuple[object, ...]) -> bool:
    try:
        hash(key)
    except TypeError:  # an unhashable argument, refused by its check, not by the cache
        return False
    return True


def _cut(mesh: MeshData, sides: PlaneSides, options: CapOptions, both: bool, planar: bool) -> SliceResult:
    sizes = mesh.face_sizes
    lead = leading_triangles(mesh.face_offsets)
    face_size = _face_size(sizes, lead)
    fmax, fmin = sides.face_range(mesh, face_size, lead)
    crossed = (fmax > 0) & (fmin < 0)
    any_crossed = bool(crossed.any())
    if not any_crossed:
        missed = _missed_unless_split(mesh, sides, fmax, fmin)
        if missed is not None:
            return missed
    fanned = False
    if any_crossed and face_size != 3 and not planar:
        fan = faces_to_fan(mesh, sides.side, crossed.nonzero()[0], sides.snap_distance)
        if len(fan):
            mesh, fmax, fmin = _fanned(mesh, sides, Fans.of(mesh.face_offsets, fan), fmax, fmin)
            face_size, fanned, sizes = 0, True, mesh.face_sizes
            lead = leading_triangles(mesh.face_offsets)
    layout = lay_out(mesh, sides, face_size, fmax, fmin, sizes, lead, both, None if fanned else crossed)
    shared = CutValues(layout, options)
    upper = _half(1, layout, options, shared)
    lower = (
        _half(-1, layout, options, shared, upper.caps)
        if both
        else _Half(MeshData.empty(like=mesh), *_NO_CAPS, np.zeros(0, np.intp))
    )
    return SliceResult(
        upper.mesh,
        lower.mesh,
        upper.cap_faces,
        lower.cap_faces,
        upper.cap_edges,
        lower.cap_edges,
        crossings=layout.K,
        cap_loops=max(upper.loops, lower.loops),
        open_chains=max(upper.open_chains, lower.open_chains),
        upper_open_chains=upper.open_chains,
        lower_open_chains=lower.open_chains,
        lower_built=both,
        upper_kept_faces=None if fanned else upper.kept_faces,
        lower_kept_faces=None if fanned else lower.kept_faces,
    )


def _face_size(sizes: np.ndarray, lead: int) -> int:
    """The faces' corner count when all have the same, else 0; `lead` faces from the first are triangles."""
    if lead == len(sizes):
        return 3 if lead else 0
    if lead:  # a triangle and a larger face
        return 0
    return int(sizes[0]) if sizes.min() == sizes.max() else 0


def _fanned(
    mesh: MeshData, sides: PlaneSides, fans: Fans, fmax: np.ndarray, fmin: np.ndarray
) -> tuple[MeshData, np.ndarray, np.ndarray]:
    """The mesh with `fans` in place of their faces, and its faces' side ranges."""
    corner_side = sides.side[mesh.corner_verts[fans.corner_sources]].reshape(-1, 3)
    fmax, fmin = fans.face_values(fmax, corner_side.max(axis=1)), fans.face_values(fmin, corner_side.min(axis=1))
    return fanned(mesh, fans), fmax, fmin


def _missed_unless_split(mesh: MeshData, sides: PlaneSides, fmax: np.ndarray, fmin: np.ndarray) -> SliceResult | None:
    """With no face crossed, the cut misses when every face goes to one half and no vertex lies beyond
    the plane on the other side: a face lying in the plane goes to the half it faces away from."""
    side = sides.side
    above, below = bool(side.max(initial=0) > 0), bool(side.min(initial=0) < 0)
    if above and below:
        return None
    flat = (fmax == 0) & (fmin == 0)
    to_lower = sides.flat_faces_to_lower(mesh, flat)[flat]
    empty, none = MeshData.empty(like=mesh), np.zeros(0, np.int64)
    every, no_face = np.arange(mesh.num_faces), np.zeros(0, np.intp)
    if not above and to_lower.all():
        return SliceResult(empty, mesh, none, none, none, none, upper_kept_faces=no_face, lower_kept_faces=every)
    if not below and not to_lower.any():
        return SliceResult(mesh, empty, none, none, none, none, upper_kept_faces=every, lower_kept_faces=no_face)
    return None


def _half(
    h: int, layout: CutLayout, options: CapOptions, shared: CutValues, other_caps: CapFaces | None = None
) -> _Half:
    """Half `h` (1 upper, -1 lower): its whole faces, its pieces, its caps (`other_caps`: the other half's);
    `shared` holds the attribute values both halves take alike.

    Both halves fill their caps in one frame (`CutLayout.cap_xy`), so both get the same faces."""
    caps = (
        build_caps(layout.on_plane[h], layout.cap_xy, seen_from_behind=h < 0, other=other_caps)
        if options.enabled
        else None
    )
    mesh, sources = build_half(h, layout, caps if caps is not None and caps.count else None)
    carry_attributes(layout, sources, options, mesh, shared)
    n_cap = sources.cap_count
    return _Half(
        mesh,
        np.arange(mesh.num_faces - n_cap, mesh.num_faces, dtype=np.int64),
        sources.cap_edges,
        caps.loops if caps is not None else 0,
        caps.open_chains if caps is not None else 0,
        sources.faces.index,
        caps,
    )


@dataclass(frozen=True)
class _Half:
    mesh: MeshData
    cap_faces: np.ndarray
    cap_edges: np.ndarray
    loops: int
    open_chains: int
    kept_faces: np.ndarray
    caps: CapFaces | None = None


_NO_CAPS = (np.zeros(0, np.int64), np.zeros(0, np.int64), 0, 0)
