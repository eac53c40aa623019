"""The reference models of tests/data/models as core meshes (positions and faces; the OBJ's UVs are not read)."""

from __future__ import annotations

import functools
import gzip
from pathlib import Path

import numpy as np

from blade_slice.core.mesh.mesh_data import MeshData

MODELS = Path(__file__).resolve().parents[1] / "data" / "models"
REFERENCE_MODELS = ("cow", "spot", "fandisk")


def reference_model_path(name: str) -> Path:
    return MODELS / f"{name}.obj.gz"


@functools.cache
def reference_model(name: str) -> MeshData:
    positions, faces = [], []
    with gzip.open(reference_model_path(name), "rt") as lines:
        for line in lines:
            if line.startswith("v "):
                positions.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                faces.append([int(corner.split("/")[0]) - 1 for corner in line.split()[1:]])
    return MeshData.from_pydata(np.array(positions), faces)
