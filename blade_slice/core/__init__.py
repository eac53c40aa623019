"""The slicing engine: plain Python on numpy, no Blender imports."""

from .mesh_data import Attribute, MeshData

__all__ = ["Attribute", "MeshData"]
