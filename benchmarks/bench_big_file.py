"""A cut in a big file (issue 18): each cut in a file of N more objects over the same cut in an empty file.

The file's other objects are empty mesh objects sharing one mesh (kitbash
stand-ins), in the scene's collection or spread over new collections; they are
made before and removed after each round's turn in the big file, so the two
files take turns in one process. A cut's time is what the artist waits for: the
operator or the stroke, and the view-layer update that Blender's event loop
runs after it (`bpy.ops` runs it too); the file is updated before the cut, as it
is when the artist starts one. Blender's own Duplicate (Shift D) of the same
prop is the reference: it links one object, so after it the depsgraph rebuilds
its relations once. "rebuilds" is what the cut added in the big file over what
Duplicate added: 1.0 is a cut that costs the file only the one rebuild any new
object does. The shatters break SHATTERED of the stroke's props into PIECES each (`shatter_objects`, as a script
or the bake does; with physics the pieces glued). With --against REVISION the shatters run also as the package was
at REVISION, in the same turns.

Run: python benchmarks/bench_big_file.py [--objects N ...] [--collections C] [--rounds R] [--against REVISION]
     [WORD ...]   (needs the bpy module)
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import statistics
import sys
import time
from collections.abc import Callable
from types import ModuleType

import bpy  # isort: skip  (first: the bmesh module exists only once bpy is loaded)

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from benchmarks import slice_scenes  # noqa: E402
from blade_slice.cut import fragments, slicing  # noqa: E402
from blade_slice.ui.operators import cut_objects  # noqa: E402

ROUNDS = 5
PROPS = 12
SHATTERED, PIECES = 3, 8
GLUE = 10.0  # the shatter operator's default breaking threshold


class Filler:
    """`count` empty mesh objects in the file while it is entered, in `collections` new collections (0: the
    scene's own); all removed again on leaving."""

    def __init__(self, count: int, collections: int = 0) -> None:
        self.count, self.collections = count, collections
        self.made: list[bpy.types.ID] = []

    def __enter__(self) -> Filler:
        scene = bpy.context.scene
        mesh = bpy.data.meshes.new("filler")
        holders = [bpy.data.collections.new(f"filler {k}") for k in range(self.collections)]
        for holder in holders:
            scene.collection.children.link(holder)
        targets = holders or [scene.collection]
        objects = [bpy.data.objects.new(f"filler {k}", mesh) for k in range(self.count)]
        for k, obj in enumerate(objects):
            targets[k % len(targets)].objects.link(obj)
        self.made = [*objects, *holders, mesh]
        bpy.context.view_layer.update()
        return self

    def __exit__(self, *_: object) -> None:
        bpy.data.batch_remove(self.made)
        bpy.context.view_layer.update()


def time_stroke(props: list[bpy.types.Object], physics: bool) -> float:
    """Seconds for one stroke (`cut_objects`, as blade mode cuts) across fresh copies of `props`, and the update
    after it; the copies and their pieces are removed afterwards."""
    copies = [prop.copy() for prop in props]
    for copy in copies:
        bpy.context.collection.objects.link(copy)
    options = slicing.SliceOptions(physics=physics)
    before = set(bpy.data.objects.keys()) - {copy.name for copy in copies}
    view_layer = bpy.context.view_layer
    view_layer.update()
    start = time.perf_counter()
    made = cut_objects(bpy.context, copies, slice_scenes.STROKE_CO, slice_scenes.STROKE_NO, options, lambda *_: None)
    view_layer.update()
    elapsed = time.perf_counter() - start
    assert len(made) == 2 * len(props), f"{len(made)} pieces"
    _remove_new(before)
    return elapsed


def time_shatter(props: list[bpy.types.Object], physics: bool, package: ModuleType = blade_slice) -> float:
    """Seconds for `shatter_objects` of fresh copies of `props` into PIECES each, glued with physics, and the update
    after it (`package`: blade_slice, or the package at a revision, `slice_scenes.package_at`); the copies and
    the pieces are removed afterwards."""
    shatter = importlib.import_module(f"{package.__name__}.cut.shatter")
    copies = [prop.copy() for prop in props]
    for copy in copies:
        bpy.context.collection.objects.link(copy)
    output = shatter.OutputOptions(glue=GLUE if physics else 0.0)
    before = set(bpy.data.objects.keys()) - {copy.name for copy in copies}
    view_layer = bpy.context.view_layer
    view_layer.update()
    start = time.perf_counter()
    made = shatter.shatter_objects(copies, PIECES, seed=1, output=output, physics=physics)
    view_layer.update()
    elapsed = time.perf_counter() - start
    assert len(made) >= PIECES * len(props), f"{len(made)} pieces"
    _remove_new(before)
    return elapsed


def time_duplicate(source: bpy.types.Object) -> float:
    """Seconds for Blender's Duplicate of `source` (and the update after it, which `bpy.ops` runs)."""
    slice_scenes.select_only(source)
    before = set(bpy.data.objects.keys())
    bpy.context.view_layer.update()
    start = time.perf_counter()
    bpy.ops.object.duplicate()
    elapsed = time.perf_counter() - start
    _remove_new(before)
    return elapsed


def _remove_new(before: set[str]) -> None:
    for name in set(bpy.data.objects.keys()) - before:
        if name in bpy.data.objects:  # not a collision helper removed with its piece
            fragments.remove_object(bpy.data.objects[name], update_view_layer=False)
    bpy.context.view_layer.update()


REFERENCE = "Duplicate (Shift D) of the 10k prop: the reference"
CUT, CUT_PHYSICS = "blade.slice of the 10k prop, no physics", "the same, with rigid bodies"
STROKE, STROKE_PHYSICS = f"a stroke over {PROPS} props, no physics", f"a stroke over {PROPS} props, with rigid bodies"
SHATTER = f"shatter_objects: {SHATTERED} props into {PIECES} pieces, no physics"
SHATTER_PHYSICS = f"shatter_objects: {SHATTERED} props into {PIECES} glued pieces, with rigid bodies"


def measures(
    prop: bpy.types.Object, props: list[bpy.types.Object], base: tuple[str, ModuleType] | None = None
) -> dict[str, Callable[[], float]]:
    """The runs, the reference first: `prop` is the 10k prop (`slice_scenes.triangulated_sphere(72, 70)`),
    `props` those of `slice_scenes.props_in_a_row`; `base`: a revision and the package at it, whose shatters
    run too."""
    shattered = props[:SHATTERED]
    runs = {
        REFERENCE: lambda: time_duplicate(prop),
        CUT: lambda: slice_scenes.time_blade_slice(prop, False),
        CUT_PHYSICS: lambda: slice_scenes.time_blade_slice(prop, True),
        STROKE: lambda: time_stroke(props, False),
        STROKE_PHYSICS: lambda: time_stroke(props, True),
        SHATTER: lambda: time_shatter(shattered, False),
        SHATTER_PHYSICS: lambda: time_shatter(shattered, True),
    }
    if base is not None:
        revision, package = base
        runs[f"{SHATTER}, at {revision}"] = lambda: time_shatter(shattered, False, package)
        runs[f"{SHATTER_PHYSICS}, at {revision}"] = lambda: time_shatter(shattered, True, package)
    return runs


def big_over_empty(
    runs: dict[str, Callable[[], float]], objects: int, collections: int = 0, rounds: int = ROUNDS
) -> dict[str, tuple[float, float]]:
    """For each of `runs`: the median seconds (in an empty file, in one of `objects` more objects), the files
    taken in turns `rounds` times after a warm-up of each."""
    spent: dict[str, tuple[list[float], list[float]]] = {name: ([], []) for name in runs}
    for turn in range(rounds + 1):
        for name, run in runs.items():
            empty = run()
            if turn:
                spent[name][0].append(empty)
        with Filler(objects, collections):
            for name, run in runs.items():
                big = run()
                if turn:
                    spent[name][1].append(big)
    return {name: (statistics.median(empty), statistics.median(big)) for name, (empty, big) in spent.items()}


def print_table(times: dict[str, tuple[float, float]], objects: int, collections: int) -> None:
    where = f"in {collections} collections" if collections else "in the scene's collection"
    print(f"{objects:,} more objects ({where}); medians of the turns, ms")
    print("| cut | empty file | big file | big / empty | rebuilds |")
    print("|---|---|---|---|---|")
    reference = next(iter(times.values()))
    added = reference[1] - reference[0]
    for name, (empty, big) in times.items():
        rebuilds = f"{(big - empty) / added:.2f}" if added > 0 else "-"
        print(f"| {name} | {empty * 1e3:.1f} | {big * 1e3:.1f} | {big / empty:.2f}x | {rebuilds} |", flush=True)


def main() -> None:
    arguments = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    arguments.add_argument("--objects", type=int, nargs="+", default=[2000], help="the big files' sizes")
    arguments.add_argument("--collections", type=int, default=0, help="spread over this many collections")
    arguments.add_argument("--rounds", type=int, default=ROUNDS)
    arguments.add_argument("--against", metavar="REVISION", help="also the shatters as they were at this revision")
    arguments.add_argument("words", nargs="*", help="only the cuts named by one of these words")
    args = arguments.parse_args()
    base = slice_scenes.fresh_session(args.against)
    try:
        prop = slice_scenes.triangulated_sphere(72, 70)
        props = slice_scenes.props_in_a_row(PROPS)
        runs = measures(prop, props, None if base is None else (args.against, base))
        chosen = {name: run for name, run in runs.items() if not args.words or any(w in name for w in args.words)}
        runs = {**dict([next(iter(runs.items()))]), **chosen}  # the reference first, always
        for objects in args.objects:
            print_table(big_over_empty(runs, objects, args.collections, args.rounds), objects, args.collections)
    finally:
        blade_slice.unregister()


if __name__ == "__main__":
    main()
