"""How blade mode's pieces move: no piece shot away, none under the ground, none out of the scene.

Every scene is driven through the public scripted stay, as the modal drives it:

    with blade_slice.blade_stay(context, view, view) as stay:
        stay.stroke(start_px, end_px)
        stay.step(frames)

then played on for 120 frames. Over every frame from the first cut to the
end, each body the cuts made or could touch is measured: its peak speed
against its bound (its source's speed, plus its own launch speed, plus
sqrt(2 g h) for its height over the ground), how far it rose above what its
launch allows, its lowest vertex against the ground's top, and whether it left
the scene. Then the scene is played again from frame 1, as a render or a
reopened file plays it ("replay"), and, with the kept live run released, the
simulation is run again by Bullet from frame 1 ("re-sim"); each one's
positions are compared with the live run's, frame by frame.

Run: python benchmarks/bench_feel.py [scene ...]   (needs the bpy module)
     python benchmarks/bench_feel.py --replays [scene ...]   20 replays and 20 reloads of each, against live
"""

from __future__ import annotations

import math
import pathlib
import sys
import tempfile
import time
from dataclasses import dataclass, field

import bpy
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402
from blade_slice.cut import fragments  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402
from blade_slice.physics import handoff, live_run, rigid_bodies  # noqa: E402
from demo import blade_demo  # noqa: E402
from tests.support import primitives  # noqa: E402
from tests.support.ground import passive_ground  # noqa: E402
from tests.support.views import look_at, orthographic_projection  # noqa: E402

AFTER = 120  # frames played after leaving blade mode
GRAVITY = 9.81
SPEED_FACTOR, RISE_SLACK, SINK_SLACK = 1.5, 0.1, 0.01  # the targets
PIXELS, HALF_VIEW = 1000, 8.0  # the front view: 1000 px across 16 m
SPLIT_IMPULSE = True  # as blade_slice makes a world (the demo sets its own)


@dataclass
class FrontView:
    """An orthographic view along +y, as a region and its region_3d for blade mode's stroke-to-plane path."""

    width: int = PIXELS
    height: int = PIXELS
    view_location: tuple = (0.0, 0.0, 1.0)
    is_perspective: bool = False
    view_perspective: str = "ORTHO"
    view_matrix: np.ndarray = field(default_factory=lambda: look_at((0.0, -30.0, 1.0), (0.0, 0.0, 1.0)))

    @property
    def perspective_matrix(self) -> np.ndarray:
        h = HALF_VIEW
        return orthographic_projection(-h, h, -h, h, 0.1, 100.0) @ self.view_matrix

    def pixel(self, x: float, z: float) -> tuple[float, float]:
        ndc = self.perspective_matrix @ np.array([x, 0.0, z, 1.0])
        return ((ndc[0] / ndc[3] + 1) * self.width / 2, (ndc[1] / ndc[3] + 1) * self.height / 2)

    def stroke(self, a: tuple[float, float], b: tuple[float, float]) -> tuple:
        return self.pixel(*a), self.pixel(*b)


@dataclass
class Plan:
    """A scene to build, when blade mode starts and ends, and the strokes (frame -> (start px, end px))."""

    build: object
    enter: int
    leave: int
    strokes: dict
    settings: dict = field(default_factory=dict)
    view: object = None


def new_scene(end: int = 250) -> bpy.types.Scene:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, end
    world = rigid_bodies.ensure_rigid_body_world(scene)
    world.use_split_impulse = SPLIT_IMPULSE
    world.point_cache.frame_start, world.point_cache.frame_end = 1, end
    passive_ground(world, 60)
    return scene


def body(obj: bpy.types.Object, shape: str = "CONVEX_HULL") -> bpy.types.Object:
    bpy.context.view_layer.update()
    bpy.context.scene.rigidbody_world.collection.objects.link(obj)
    obj.rigid_body.collision_shape = shape
    obj.rigid_body.mass = 5.0
    return obj


def cube(location, size: float) -> bpy.types.Object:
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    return body(bpy.context.object, "BOX")


def sphere(location, radius: float) -> bpy.types.Object:
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=radius, location=location)
    return body(bpy.context.object)


def extra_bodies(count: int) -> None:
    """Boxes that fall and come to rest beside the row, left and right of the stroke's reach."""
    for k in range(count):
        side = 1 if k % 2 else -1
        cube((side * (5.5 + 0.9 * (k // 2 % 5)), 0.9 * (k // 10) - 4, 0.2 + 0.6 * (k % 3)), 0.4)


def sphere_scene(direction: str, stay: int) -> Plan:
    view = FrontView()
    line = ((-1.0, 0.5), (1.0, 0.5)) if direction == "horizontal" else ((0.0, -0.3), (0.0, 1.3))

    def build():
        new_scene()
        sphere((0, 0, 0.5), 0.5)

    return Plan(build, 10, 10 + stay, {10: view.stroke(*line)}, view=view)


def row_scene(stay: int, extra: int = 0, at: int = 10) -> Plan:
    view = FrontView()

    def build():
        new_scene(end=at + stay + AFTER + 10)
        for k in range(12):
            sphere((0.65 * (k - 5.5), 0, 0.3), 0.3)
        extra_bodies(extra)

    return Plan(build, at, at + stay, {at: view.stroke((-4.5, 0.12), (4.5, 0.48))}, view=view)


def falling_cube_scene() -> Plan:
    view = FrontView()
    start_height = 0.6 + 3.0**2 / (2 * GRAVITY)
    fall = math.sqrt(2 * (start_height - 0.6) / GRAVITY)  # seconds to 0.6 m, at 3 m/s
    frame = 1 + round(fall * 24)

    def build():
        new_scene()
        cube((0, 0, start_height), 0.5)

    return Plan(build, frame, frame + 20, {frame: view.stroke((0.05, -0.5), (-0.05, 2.0))}, view=view)


def suzanne_scene(subdivided: bool) -> Plan:
    view = FrontView()

    def build():
        new_scene()
        bpy.ops.mesh.primitive_monkey_add(size=1.0, location=(0, 0, 0.6), rotation=(0.0, 0.0, 0.0))
        suzanne = bpy.context.object
        suzanne.name = "Suzanne"
        if subdivided:
            suzanne.modifiers.new("Subdivision", "SUBSURF").levels = 2
            with bpy.context.temp_override(object=suzanne, active_object=suzanne):
                bpy.ops.object.modifier_apply(modifier="Subdivision")
        body(suzanne)

    strokes = {
        30: view.stroke((-1.0, 0.55), (1.0, 0.75)),
        32: view.stroke((0.1, -0.2), (-0.1, 1.5)),
        34: view.stroke((-1.0, 1.2), (1.0, 0.1)),
    }
    return Plan(build, 30, 60, strokes, view=view)


def channel_scene() -> Plan:
    view = FrontView()

    def build():
        new_scene()
        mesh = mesh_io.write_mesh(primitives.c_prism(1.2, 1.0, 0.6, 0.3, 0.45), "Channel")
        channel = bpy.data.objects.new("Channel", mesh)
        bpy.context.scene.collection.objects.link(channel)
        channel.location, channel.rotation_euler = (0, 0, 0.6), (math.pi / 2, -math.pi / 2, 0)
        body(channel)

    return Plan(build, 20, 50, {20: view.stroke((-1.0, 0.95), (1.0, 0.95))}, view=view)


def stack_scene() -> Plan:
    view = FrontView()

    def build():
        new_scene()
        for k in range(10):
            cube((0, 0, 0.2 + 0.4 * k), 0.4)

    return Plan(build, 20, 50, {20: view.stroke((0.0, -0.3), (0.0, 4.3))}, view=view)


def demo_scene() -> Plan:
    frames = blade_demo.BLADE_OFF + AFTER + 10

    def build():
        scene = blade_demo.build_scene(frames)
        return blade_demo.CameraView.of(scene.camera, scene, blade_demo.Vector((0.0, 0.0, 0.6)))

    strokes = {frame: (start, end) for frame, start, end in blade_demo.STROKES}
    return Plan(build, blade_demo.BLADE_ON, blade_demo.BLADE_OFF, strokes, {"separation_speed": 1.2})


SCENES = {
    "demo": demo_scene,
    **{
        f"sphere {d} {s}": (lambda d=d, s=s: sphere_scene(d, s))
        for d in ("horizontal", "vertical")
        for s in (5, 20, 80, 200)
    },
    "row 20": lambda: row_scene(20),
    "row 80": lambda: row_scene(80),
    "falling cube": falling_cube_scene,
    "suzanne": lambda: suzanne_scene(False),
    "suzanne subdivided": lambda: suzanne_scene(True),
    "U-channel": channel_scene,
    "stack of 10": stack_scene,
    "row +100 at 240": lambda: row_scene(20, extra=100, at=240),
}


REPLAY_SCENES = ("demo", "suzanne", "stack of 10", "row +100 at 240", "sphere horizontal 20", "row 20")


@dataclass
class Track:
    """Where a body was on each frame, and what bounds its motion."""

    obj: bpy.types.Object
    local: np.ndarray  # its vertices, object space
    centres: dict = field(default_factory=dict)
    lowest: dict = field(default_factory=dict)
    name: str = field(init=False)  # to find it again in a reopened file

    def __post_init__(self) -> None:
        self.name = self.obj.name


def frame_step(scene: bpy.types.Scene, frame: int) -> float:
    return float(rigid_bodies.step_times(scene, frame, frame)[0])


def tracked(scene: bpy.types.Scene) -> list[Track]:
    bodies = [
        obj
        for obj in scene.rigidbody_world.collection.all_objects
        if obj.rigid_body is not None and obj.rigid_body.type == "ACTIVE" and not obj.get("blade_collision_part")
    ]
    tracks = []
    for obj in bodies:
        local = np.empty(3 * len(obj.data.vertices))
        obj.data.vertices.foreach_get("co", local)
        tracks.append(Track(obj, local.reshape(-1, 3)))
    return tracks


def record(tracks: list[Track], frame: int) -> None:
    for track in tracks:
        matrix = np.array(track.obj.matrix_world)
        track.centres[frame] = matrix[:3, 3].copy()
        track.lowest[frame] = float((track.local @ matrix[2, :3] + matrix[2, 3]).min())


@dataclass
class Row:
    name: str
    pieces: int
    worst_speed: float = 0.0
    worst_bound: float = 1.0
    worst_rise: float = -math.inf  # over what the launch's vertical speed allows
    worst_energy_rise: float = -math.inf  # over what the launch's kinetic energy allows
    lowest: float = math.inf
    lowest_at: str = ""
    peak_at: str = ""
    out: int = 0
    replay: float = 0.0  # live against a playback from frame 1: what renders
    resimulated: float = 0.0  # live against Bullet simulating again from frame 1
    tracks: list = field(default_factory=list, repr=False)
    leave_ms: float = 0.0


def run(name: str, plan: Plan, resimulate: bool = True) -> Row:
    """Drive the scene's stay live and measure it; with `resimulate`, the kept live run is released at the end."""
    view = plan.build() or plan.view
    scene = bpy.context.scene
    ground = np.array(
        [
            np.array(scene.objects["Ground"].matrix_world) @ (*corner, 1.0)
            for corner in scene.objects["Ground"].bound_box
        ]
    )
    xs, ys = np.abs(ground[:, 0]).max(), np.abs(ground[:, 1]).max()
    start = scene.frame_start
    positions: dict[str, dict[int, np.ndarray]] = {}

    def remember(frame):
        for obj in scene.rigidbody_world.collection.all_objects:
            positions.setdefault(obj.name, {})[frame] = np.array(obj.matrix_world.translation)

    scene.frame_set(start)
    remember(start)
    for frame in range(start + 1, plan.enter + 1):
        scene.frame_set(frame)
        remember(frame)
    first_cut = min(plan.strokes)
    end = plan.leave + AFTER
    tracks: list[Track] = []
    with blade_slice.blade_stay(bpy.context, view, view, **plan.settings) as stay:
        while scene.frame_current < plan.leave:
            frame = scene.frame_current
            if frame in plan.strokes:
                stay.stroke(*plan.strokes[frame])
                known = {track.obj.name for track in tracks}
                tracks += [track for track in tracked(scene) if track.obj.name not in known]
            if frame >= first_cut:
                record(tracks, frame)
            stay.step(1)
            remember(scene.frame_current)
        began = time.perf_counter()
    leave_ms = 1000 * (time.perf_counter() - began)
    for frame in range(plan.leave, end + 1):
        if frame > plan.leave:
            scene.frame_set(frame)
        remember(frame)
        record(tracks, frame)
    tracks = [t for t in tracks if not t.obj.hide_render]  # the cut sources are out of play
    pieces = [t for t in tracks if handoff.FLIGHT_KEY in t.obj]
    row = Row(name, len(pieces), leave_ms=leave_ms)
    launch_top = max((float(np.linalg.norm(t.obj[handoff.FLIGHT_KEY]["velocity"])) for t in pieces), default=0.0)
    for track in tracks:
        frames = sorted(track.centres)
        launched = track.obj.get(handoff.FLIGHT_KEY)
        born = int(launched["frame"]) if launched else first_cut
        frames = [f for f in frames if f >= born]
        centres = np.array([track.centres[f] for f in frames])
        if launched:
            velocity = np.array(launched["velocity"])
            source = _source_velocity(scene, track.obj.get(fragments.SOURCE_KEY, ""), born, positions)
            bound_speed = float(np.linalg.norm(source) + np.linalg.norm(velocity - source))
        else:
            velocity = (centres[1] - centres[0]) / frame_step(scene, frames[1]) if len(frames) > 1 else np.zeros(3)
            bound_speed = float(np.linalg.norm(velocity)) + launch_top
        height = max(float(centres[0][2]), 0.0)
        bound = bound_speed + math.sqrt(2 * GRAVITY * height)
        steps = np.array([frame_step(scene, f) for f in frames[1:]])
        speeds = np.linalg.norm(np.diff(centres, axis=0), axis=1) / np.maximum(steps, 1e-9)
        peak = float(speeds.max()) if len(speeds) else 0.0
        if peak / bound > row.worst_speed / row.worst_bound:
            row.worst_speed, row.worst_bound = peak, bound
            row.peak_at = f"{track.obj.name}@{frames[1 + int(speeds.argmax())]}"
        # A piece shows one launch step back from its cut pose until it collides: it rises from the cut pose.
        cut_pose = frames.index(born + handoff.SOLID_STEPS) if launched and born + handoff.SOLID_STEPS in frames else 0
        rise = float(centres[cut_pose:, 2].max() - centres[cut_pose][2])
        row.worst_rise = max(row.worst_rise, rise - max(float(velocity[2]), 0.0) ** 2 / (2 * GRAVITY))
        spin = np.array(launched["angular"]) if launched else np.zeros(3)
        reach = float(np.linalg.norm(track.local @ np.array(track.obj.matrix_world)[:3, :3].T, axis=1).max())
        energy = (float(velocity @ velocity) + float(spin @ spin) * reach**2) / (2 * GRAVITY)  # w.Iw/m <= |w|^2 r^2
        row.worst_energy_rise = max(row.worst_energy_rise, rise - energy)
        low = min(frames, key=track.lowest.get)
        if track.lowest[low] < row.lowest:
            row.lowest, row.lowest_at = track.lowest[low], f"{track.obj.name}@{low}"
        row.out += int(bool((np.abs(centres[:, 0]) > xs).any() or (np.abs(centres[:, 1]) > ys).any()))
    row.tracks = tracks
    row.replay = _replay_difference(scene, tracks, first_cut, end)
    if resimulate:
        live_run.release(scene)
        scene.rigidbody_world.time_scale = scene.rigidbody_world.time_scale  # outdated: re-simulates from the start
        row.resimulated = _replay_difference(scene, tracks, first_cut, end)
    return row


def _source_velocity(scene: bpy.types.Scene, name: str, frame: int, positions: dict) -> np.ndarray:
    """How a piece's source moved when it was cut: its own launch if it was a piece not yet dynamic."""
    source = scene.objects.get(name)
    launched = source.get(handoff.FLIGHT_KEY) if source is not None else None
    if launched and frame <= handoff.release_frame(int(launched["frame"])):
        return np.array(launched["velocity"])
    path = positions.get(name, {})
    if frame not in path or frame - 1 not in path:
        return np.zeros(3)
    return (path[frame] - path[frame - 1]) / frame_step(scene, frame)


def _replay_difference(scene: bpy.types.Scene, tracks: list[Track], first: int, end: int) -> float:
    """The largest distance between a body's live positions and a playback's from the scene's start, over first..end."""
    worst = 0.0
    for frame in range(scene.frame_start, end + 1):
        scene.frame_set(frame)
        if frame >= first:
            for track in tracks:
                if frame in track.centres:
                    live = track.centres[frame]
                    obj = scene.objects[track.name]
                    worst = max(worst, float(np.linalg.norm(np.array(obj.matrix_world.translation) - live)))
    return worst


def replay_agreement(name: str, runs: int, path: str) -> str:
    """Run a scene live (`run`, the kept run not released), then play it `runs` times from frame 1 and
    reopen it saved and play it `runs` times, each against the live run."""
    row = run(name, SCENES[name](), resimulate=False)
    scene = bpy.context.scene
    first, end = min(row.tracks[0].centres), scene.frame_current
    bpy.ops.wm.save_as_mainfile(filepath=path)
    replays = [_replay_difference(bpy.context.scene, row.tracks, first, end) for _ in range(runs)]
    reloads = []
    for _ in range(runs):
        bpy.ops.wm.open_mainfile(filepath=path)
        reloads.append(_replay_difference(bpy.context.scene, row.tracks, first, end))
    within = sum(gap < 1e-3 for gap in replays), sum(gap < 1e-3 for gap in reloads)
    return (
        f"{name:22} against the live run: {within[0]} of {runs} replays and {within[1]} of {runs} reloads "
        f"within 1 mm (worst {max(replays):.2g} m, {max(reloads):.2g} m)"
    )


def main(names: list[str]) -> None:
    """Print the table for the named scenes (all by default); `--no-split-impulse` turns the world's off."""
    global SPLIT_IMPULSE
    SPLIT_IMPULSE = "--no-split-impulse" not in names
    replays = "--replays" in names
    names = [name for name in names if not name.startswith("--")]
    if replays:
        blade_slice.register()
        with tempfile.TemporaryDirectory() as folder:
            for name in names or REPLAY_SCENES:
                print(replay_agreement(name, 20, str(pathlib.Path(folder) / "stay.blend")), flush=True)
        return
    blade_slice.register()
    print(
        f"{'scene':22} {'pieces':>6} {'peak/bound (m/s)':>18} {'ratio':>6} {'rise: vz':>8} {'energy':>7} "
        f"{'lowest (m)':>10} {'out':>4} {'replay Δ (m)':>12} {'re-sim Δ (m)':>12} {'leave (ms)':>10}"
    )
    rows = []
    for name in names or SCENES:
        row = run(name, SCENES[name]())
        rows.append(row)
        print(
            f"{row.name:22} {row.pieces:6d} {row.worst_speed:8.2f}/{row.worst_bound:<9.2f} "
            f"{row.worst_speed / row.worst_bound:6.2f} {row.worst_rise:8.3f} {row.worst_energy_rise:7.3f} "
            f"{row.lowest:10.3f} {row.out:4d} "
            f"{row.replay:12.2g} {row.resimulated:12.2g} {row.leave_ms:10.1f}  "
            f"lowest: {row.lowest_at}, peak: {row.peak_at}",
            flush=True,
        )
    failed = [
        r.name
        for r in rows
        if r.worst_speed > SPEED_FACTOR * r.worst_bound
        or r.worst_energy_rise > RISE_SLACK
        or r.lowest < -SINK_SLACK
        or r.out
    ]
    print("targets met in every scene" if not failed else f"targets missed in: {', '.join(failed)}")


if __name__ == "__main__":
    main(sys.argv[1:])
