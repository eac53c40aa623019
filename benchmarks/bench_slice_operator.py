"""Time `bpy.ops.blade.slice` end to end against what Blender offers today.

The reference is `bmesh.ops.bisect_plane` plus `bmesh.ops.triangle_fill` on the
cut, once for each side, each written to a new mesh (`slice_scenes`). Both run
in this process on the same mesh and plane, in turns; read the ratio, the
absolute times move with the machine. `bench_speed.py` gives issue 18's table.

Run: python benchmarks/bench_slice_operator.py   (needs the bpy module)
"""

from __future__ import annotations

import pathlib
import sys

import bpy

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from benchmarks import slice_scenes  # noqa: E402


def main() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blade_slice.register()
    try:
        print("blade.slice end to end (caps included) vs bmesh bisect_plane + triangle_fill x2, median, in turns")
        for label, make in slice_scenes.MESHES.items():
            source = make()
            triangles = len(source.data.polygons)
            rounds = 5 if triangles > 50_000 else 15
            reference, modelling, with_physics = slice_scenes.in_turns(
                [
                    lambda source=source: slice_scenes.time_reference(source),
                    lambda source=source: slice_scenes.time_blade_slice(source, physics=False),
                    lambda source=source: slice_scenes.time_blade_slice(source, physics=True),
                ],
                rounds,
            )
            print(
                f"  {label:>9} {triangles:>8,} tris: bmesh {reference * 1e3:7.1f} ms   "
                f"blade.slice {modelling * 1e3:6.1f} ms ({reference / modelling:5.1f}x faster), "
                f"with rigid bodies {with_physics * 1e3:6.1f} ms ({reference / with_physics:5.1f}x)"
            )
            blade_slice.cut.fragments.remove_object(source)
    finally:
        blade_slice.unregister()


if __name__ == "__main__":
    main()
