"""The slicing engine: plain Python on numpy, no Blender imports.

>>> from blade_slice.core import MeshData, slice_mesh, mass_properties
>>> result = slice_mesh(mesh, plane_point, plane_normal, cap_material_index=1)
>>> result.upper, result.lower  # MeshData halves, welded and capped
"""

from .mesh.mass import MassProperties, mass_properties, surface_area
from .mesh.mesh_data import Attribute, MeshData
from .slice.slicer import SliceResult, slice_mesh

__all__ = [
    "Attribute",
    "MassProperties",
    "MeshData",
    "SliceResult",
    "mass_properties",
    "slice_mesh",
    "surface_area",
]
