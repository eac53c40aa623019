"""The door's checks (a `MeshData` built from Blender's arrays) today against the package at a revision.

On the 261k UV sphere and on one of the stroke's props (`slice_scenes.props_in_a_row`), read as `blade.slice`
reads them, in turns with the package at REVISION, median of `ROUNDS`; a prop's figure is per check, of
`PROP_REPEATS` in a row (its cost is mostly numpy's per-call cost).

Run: python benchmarks/bench_door.py --against REVISION   (needs the bpy module)
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import sys
from collections.abc import Callable
from types import ModuleType

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from benchmarks import slice_scenes  # noqa: E402
from blade_slice.core import MeshData  # noqa: E402
from blade_slice.mesh.mesh_io import read_mesh  # noqa: E402

ROUNDS = 15
PROP_REPEATS = 200


def door(package: ModuleType, data: MeshData, repeats: int) -> Callable[[], float]:
    """A run for `in_turns`: the seconds of one of `repeats` checks of `data`'s arrays as `package` does them."""
    mesh_class = importlib.import_module(f"{package.__name__}.core.mesh.mesh_data").MeshData
    arrays = (data.positions, data.corner_verts, data.face_offsets, data.edges, data.corner_edges)

    def checks() -> None:
        for _ in range(repeats):
            mesh_class(*arrays)

    run = slice_scenes.timed(checks)
    return lambda: run() / repeats


def main() -> None:
    arguments = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    arguments.add_argument("--against", metavar="REVISION", required=True, help="the package to compare with")
    args = arguments.parse_args()
    base = slice_scenes.fresh_session(args.against)
    assert base is not None
    try:
        meshes = {
            "UV sphere 261k": (slice_scenes.triangulated_sphere(512, 256), 1),
            "a stroke's prop": (slice_scenes.props_in_a_row(1)[0], PROP_REPEATS),
        }
        print(f"mesh | faces | edges | {args.against} (us) | now (us) | {args.against} / now")
        for label, (source, repeats) in meshes.items():
            data, _ = read_mesh(source)
            before, after = slice_scenes.in_turns([door(base, data, repeats), door(blade_slice, data, repeats)], ROUNDS)
            print(
                f"{label} | {data.num_faces:,} | {data.num_edges:,} | {before * 1e6:.0f} | {after * 1e6:.0f} | "
                f"{before / after:.2f}x"
            )
    finally:
        blade_slice.unregister()


if __name__ == "__main__":
    main()
