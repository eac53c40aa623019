"""The core stages of a big cut that issue 18 names, today against the package at a revision, and the door's share.

For the benchmark meshes (`slice_scenes.MESHES`, read as `blade.slice` reads them), timed in turns with the
package at REVISION, median of `ROUNDS`: the door's checks (`MeshData` built from Blender's arrays), the
volume and centre of both halves (`volume_and_center`, what recentring costs) and the split of both halves
into parts (`split_parts` as `pipeline.split_into_parts` calls it). Then the door's checks over a whole
`blade.slice` of the same mesh (no physics), in turns: issue 18 asks at most 5 % at 261k.

Run: python benchmarks/bench_cut_stages.py [WORD ...] --against REVISION   (needs the bpy module)
"""

from __future__ import annotations

import argparse
import functools
import importlib
import pathlib
import sys
from collections.abc import Callable
from types import ModuleType

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from benchmarks import slice_scenes  # noqa: E402
from blade_slice.core import MeshData  # noqa: E402
from blade_slice.core.slice.slicer import slice_mesh  # noqa: E402
from blade_slice.cut import fragments  # noqa: E402
from blade_slice.mesh.mesh_io import read_mesh  # noqa: E402

ROUNDS = 15
SLIVER_SIZE = 0.02  # the default Sliver Size, in the benchmark meshes' units (their objects are unscaled)


def stages(package: ModuleType, data: MeshData, halves: list[tuple]) -> dict[str, Callable[[], object]]:
    """The timed stages, as `package` (blade_slice or the base) does them, on today's halves."""
    mesh_class = importlib.import_module(f"{package.__name__}.core.mesh.mesh_data").MeshData
    volume_and_center = importlib.import_module(f"{package.__name__}.core.mesh.mass").volume_and_center
    split_parts = importlib.import_module(f"{package.__name__}.core.mesh.parts").split_parts
    arrays = (data.positions, data.corner_verts, data.face_offsets, data.edges, data.corner_edges)
    return {
        "door's checks": lambda: mesh_class(*arrays),
        "volume and centre, both halves": lambda: [volume_and_center(half) for half, _, _ in halves],
        "parts, both halves": lambda: [
            split_parts(*half, min_size=SLIVER_SIZE, join_overlapping=True) for half in halves
        ],
    }


def main() -> None:
    arguments = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    arguments.add_argument("words", nargs="*", help="only the meshes named by one of these words")
    arguments.add_argument("--against", metavar="REVISION", required=True, help="the package to compare with")
    args = arguments.parse_args()
    base = slice_scenes.fresh_session(args.against)
    assert base is not None
    try:
        for label, make in slice_scenes.MESHES.items():
            if args.words and not any(word in label for word in args.words):
                continue
            source = make()
            data, _ = read_mesh(source)
            cut = slice_mesh(data, slice_scenes.PLANE_CO, slice_scenes.PLANE_NO)
            halves = [
                (cut.upper, cut.upper_cap_faces, cut.upper_cap_edges),
                (cut.lower, cut.lower_cap_faces, cut.lower_cap_edges),
            ]
            then, now = stages(base, data, halves), stages(blade_slice, data, halves)
            print(f"{label}, {data.num_faces:,} tris | {args.against} (ms) | now (ms) | {args.against} / now")
            for name in now:
                before, after = slice_scenes.in_turns(
                    [slice_scenes.timed(then[name]), slice_scenes.timed(now[name])], ROUNDS
                )
                print(f"  {name} | {before * 1e3:.1f} | {after * 1e3:.1f} | {before / after:.2f}x")
            door, whole = slice_scenes.in_turns(
                [
                    slice_scenes.timed(now["door's checks"]),
                    functools.partial(slice_scenes.time_blade_slice, source, False),
                ],
                ROUNDS,
            )
            print(f"  door's checks / blade.slice: {door * 1e3:.1f} / {whole * 1e3:.1f} ms = {door / whole:.1%}")
            fragments.remove_object(source)
    finally:
        blade_slice.unregister()


if __name__ == "__main__":
    main()
