"""`python3.11 dev.py demo`: blade mode from one command. Not part of the extension.

Builds a small scene of props on a passive ground - a crate with a UV-mapped
texture, a concave bracket, a ring with a hole, a barrel that went through
glTF (so its mesh is split at UV seams, as exported assets are) and Suzanne (an
open mesh) - then plays a scripted blade-mode session through the camera:
strokes in camera pixels go through the same stroke-to-plane, hit-test and cut
path as the viewport. Time slows while the blade is out; the pieces part, and
fall when time resumes. Workbench renders the frames; the blade's stroke is
drawn over the frames where it cuts. It writes a labelled contact sheet
(before, the stroke, pieces parting, at rest), an animated WebP and the .blend.

    python3.11 dev.py demo [--output DIR] [--frames N]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector
from PIL import Image, ImageDraw, ImageFont

from blade_slice import compat
from blade_slice.cut.errors import CommandError
from blade_slice.cut.slicing import SliceOptions
from blade_slice.mesh import mesh_io
from blade_slice.physics import rigid_bodies, slow_motion
from blade_slice.pipeline import file_safety
from blade_slice.pipeline.cli import addon_registered
from blade_slice.ui.blade_mode import cut_along_stroke
from tests.support import primitives

PROG = "blade_demo.py"
EXIT_OK, EXIT_ERROR = 0, 1

WIDTH, HEIGHT = 640, 360
FPS = 24
CAMERA_TARGET = (0.0, 0.0, 0.45)
DEFAULT_FRAMES = 120
BLADE_ON, BLADE_OFF = 6, 44  # frames where blade mode starts and ends
# (frame, stroke start, stroke end) in camera pixels, origin bottom left; odd frames, which the clip shows.
STROKES = (
    (13, (40, 215), (600, 150)),
    (21, (250, 330), (390, 30)),
    (29, (20, 175), (620, 235)),
)
# The contact sheet: (label, frame); None is the last frame.
SHEET = (("before", 4), ("the stroke", 13), ("pieces parting", 49), ("at rest", None))
CLIP_STEP = 2  # the clip shows every second frame, at half the scene's frame rate
CLIP_ANTIALIASING = "FXAA"  # a third of the time of Blender's default 8 samples; the clip's encoding is lossy anyway
CLIP_QUALITY = 70  # lossy WebP: about 0.35 MB for the 60 frames of the default demo
SHEET_QUALITY = 90  # JPEG
BLADE_GLOW = (90, 220, 255)  # the stroke as blade mode draws it (ui/blade_draw.py's colour), brightened
BLADE_CORE = (235, 250, 255)
BLADE_FADE_FRAMES = 6  # the stroke fades out over this many frames after its cut
SEPARATION_SPEED = 1.2


@dataclass
class CameraView:
    """The camera seen as a viewport region: what the stroke-to-plane path reads from a region and its region_3d."""

    width: int
    height: int
    view_matrix: np.ndarray
    perspective_matrix: np.ndarray
    view_location: tuple
    is_perspective: bool = True
    view_perspective: str = "CAMERA"

    @classmethod
    def of(cls, camera: bpy.types.Object, scene: bpy.types.Scene, target: Vector) -> CameraView:
        depsgraph = bpy.context.evaluated_depsgraph_get()
        projection = camera.calc_matrix_camera(depsgraph, x=WIDTH, y=HEIGHT)
        view = camera.matrix_world.inverted()
        return cls(
            WIDTH, HEIGHT, np.array(view), np.array(projection @ view), tuple(target), camera.data.type == "PERSP"
        )


@dataclass
class DemoReport:
    cut_seconds: list = field(default_factory=list)
    objects_cut: list = field(default_factory=list)
    pieces: int = 0
    images: list = field(default_factory=list)
    sheet: Path | None = None
    clip: Path | None = None
    clip_frames: int = 0
    blend: Path | None = None


def run_demo(output: Path, frames: int = DEFAULT_FRAMES) -> DemoReport:
    if frames < 1:
        raise CommandError(f"--frames must be at least 1, got {frames}")
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    sheet_frames = {frames if frame is None else frame: label for label, frame in SHEET}
    sheet_frames = {frame: label for frame, label in sheet_frames.items() if frame <= frames}
    scene = build_scene(frames)
    view = CameraView.of(scene.camera, scene, Vector(CAMERA_TARGET))
    options = SliceOptions(separation_speed=SEPARATION_SPEED)
    report = DemoReport()
    strokes = {frame: (start, end) for frame, start, end in STROKES}
    clip, sheet = [], []
    with tempfile.TemporaryDirectory() as scratch:
        for frame in range(1, frames + 1):
            scene.frame_set(frame)
            if frame == BLADE_ON:
                slow_motion.begin_slow_motion(scene)
            if frame == BLADE_OFF:  # as blade mode does when it ends: pieces in flight go to the simulation
                slow_motion.end_slow_motion(scene)
            if frame in strokes:
                began = time.perf_counter()
                made = cut_along_stroke(bpy.context, view, view, *strokes[frame], options, _print_report)
                report.cut_seconds.append(time.perf_counter() - began)
                report.objects_cut.append(len(made) // 2)
            wanted = frame in sheet_frames, (frame - 1) % CLIP_STEP == 0
            if not any(wanted):
                continue
            antialiasing = "8" if wanted[0] else CLIP_ANTIALIASING
            still = Image.open(render_frame(scene, Path(scratch) / "frame.png", antialiasing)).convert("RGB")
            still = draw_strokes(still, frame)
            if wanted[1]:
                clip.append(still)
            if wanted[0]:
                path = output / f"frame_{frame:03d}.png"
                still.save(path)
                report.images.append(path)
                sheet.append((sheet_frames[frame], still))
    report.sheet = contact_sheet(sheet, output / "contact_sheet.jpg")
    report.clip, report.clip_frames = save_clip(clip, output / "blade_demo.webp"), len(clip)
    report.pieces = sum(1 for obj in scene.objects if obj.get("blade_slice_cuts") and obj.visible_get())
    report.blend = output / "blade_demo.blend"
    scene.frame_set(1)
    bpy.ops.wm.save_as_mainfile(filepath=str(report.blend), check_existing=False)
    print_summary(report)
    return report


def draw_strokes(image: Image.Image, frame: int) -> Image.Image:
    """The blade's strokes over a frame: bright on the frame of their cut, fading over the frames after it."""
    layer = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    for cut_frame, start, end in STROKES:
        age = frame - cut_frame
        if not 0 <= age < BLADE_FADE_FRAMES:
            continue
        alpha = 1.0 - age / BLADE_FADE_FRAMES
        line = [(x, image.height - 1 - y) for x, y in (start, end)]  # strokes count pixels from the bottom
        draw.line(line, fill=(*BLADE_GLOW, round(110 * alpha)), width=11)
        draw.line(line, fill=(*BLADE_GLOW, round(200 * alpha)), width=5)
        draw.line(line, fill=(*BLADE_CORE, round(255 * alpha)), width=2)
    return Image.alpha_composite(image.convert("RGBA"), layer).convert("RGB")


def build_scene(frames: int) -> bpy.types.Scene:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    scene.render.fps = FPS
    world = rigid_bodies.ensure_rigid_body_world(scene)
    world.point_cache.frame_start, world.point_cache.frame_end = 1, frames + 10
    # The hulls of a ring's halves overlap where they were joined: split impulse
    # separates them without adding the energy that would throw them away.
    world.use_split_impulse = True
    _ground(scene)
    bpy.ops.mesh.primitive_cube_add(size=0.9, location=(-3.0, 0.0, 0.45))  # Blender's cube has UVs
    crate = bpy.context.active_object
    crate.name = "Crate"
    crate.data.materials.append(_textured_material())
    _rest_on_ground(scene, crate)
    _prop(
        "Bracket",
        primitives.c_prism(1.2, 1.0, 0.6, 0.3, 0.45),
        (-1.5, 0.0, 0.5),
        _material("Brass", (0.85, 0.6, 0.2, 1)),
        rotation=(math.pi / 2, 0.0, 0.0),
    )
    _prop(
        "Ring",
        primitives.torus(48, 16, 0.55, 0.2),
        (0.0, 0.0, 0.75),
        _material("Jade", (0.2, 0.7, 0.45, 1)),
        rotation=(math.pi / 2, 0.0, 0.0),
    )
    _rest_on_ground(scene, _gltf_barrel((1.5, 0.0, 0.5)))
    bpy.ops.mesh.primitive_monkey_add(size=1.0, location=(3.0, 0.0, 0.55))
    suzanne = bpy.context.active_object
    suzanne.name = "Suzanne"
    suzanne.data.materials.append(_material("Clay", (0.75, 0.72, 0.7, 1)))
    _rest_on_ground(scene, suzanne)
    _camera_and_light(scene)
    _render_settings(scene)
    return scene


def _ground(scene) -> None:
    # A slab with its top at z = 0, not a plane: a plane's box shape has no thickness, and pieces resting
    # on it sank into it.
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.0, 0.0, -0.25), scale=(14.0, 14.0, 0.5))
    ground = bpy.context.active_object
    ground.name = "Ground"
    ground.data.materials.append(_material("Floor", (0.18, 0.19, 0.22, 1)))
    ground.hide_select = True  # the blade cuts props, not the floor
    rigid_bodies.ensure_rigid_body_world(scene).collection.objects.link(ground)
    ground.rigid_body.type = "PASSIVE"
    ground.rigid_body.collision_shape = "BOX"


def _prop(name, data, location, material, rotation=(0.0, 0.0, 0.0)) -> bpy.types.Object:
    mesh = mesh_io.write_mesh(data, name)
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.collection.objects.link(obj)
    obj.location, obj.rotation_euler = location, rotation
    _rest_on_ground(bpy.context.scene, obj)
    return obj


def _gltf_barrel(location) -> bpy.types.Object:
    """A textured cylinder that went through a .glb and back, so its mesh is split at its UV seams."""
    bpy.ops.mesh.primitive_cylinder_add(vertices=24, radius=0.35, depth=1.0)
    made = bpy.context.active_object
    made.data.materials.append(_textured_material())
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / "barrel.glb"
        bpy.ops.export_scene.gltf(filepath=str(path), use_selection=True, export_animations=False)
        bpy.data.objects.remove(made)
        bpy.ops.import_scene.gltf(filepath=str(path))
    barrel = bpy.context.selected_objects[0]
    barrel.name = "Barrel"
    barrel.location = location
    return barrel


def _rest_on_ground(scene, obj) -> None:
    """Stand the prop on the ground (z = 0), at rest when the blade comes, and make it a rigid body."""
    bpy.context.view_layer.update()
    obj.location.z -= min((obj.matrix_world @ Vector(corner)).z for corner in obj.bound_box)
    world = rigid_bodies.ensure_rigid_body_world(scene)
    world.collection.objects.link(obj)
    obj.rigid_body.collision_shape = "CONVEX_HULL"
    obj.rigid_body.mass = 5.0


def _material(name: str, color) -> bpy.types.Material:
    material = bpy.data.materials.new(name)
    material.diffuse_color = color
    return material


def _textured_material() -> bpy.types.Material:
    image = bpy.data.images.new("Crate Grid", 512, 512)
    image.generated_type = "UV_GRID"
    material = bpy.data.materials.new("Crate")
    compat.enable_material_nodes(material)
    nodes = material.node_tree.nodes
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    material.node_tree.links.new(texture.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    return material


def _camera_and_light(scene) -> None:
    camera_data = bpy.data.cameras.new("Camera")
    camera_data.lens = 30
    camera = bpy.data.objects.new("Camera", camera_data)
    scene.collection.objects.link(camera)
    camera.location = (0.0, -6.4, 2.3)
    camera.rotation_euler = (Vector(CAMERA_TARGET) - camera.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = camera
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (0.8, 0.2, 0.6)
    scene.collection.objects.link(sun)


def _render_settings(scene) -> None:
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
    scene.render.resolution_percentage = 100
    scene.render.use_file_extension = False
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"  # the world is opaque: an alpha channel would hold only ones
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "TEXTURE"
    shading.show_shadows = True
    shading.show_cavity = True
    scene.world = bpy.data.worlds.new("Night")
    scene.world.color = (0.02, 0.025, 0.04)


def render_frame(scene, path: Path, antialiasing: str) -> Path:
    scene.render.filepath = str(path)
    scene.display.render_aa = antialiasing
    bpy.ops.render.render(write_still=True)
    return path


def contact_sheet(frames: list, path: Path, columns: int = 2) -> Path:
    """(label, image) pairs side by side in one JPEG, left to right, top down, each label on its frame."""
    width, height = frames[0][1].size
    sheet = Image.new("RGB", (columns * width, math.ceil(len(frames) / columns) * height))
    font = ImageFont.load_default(size=22)
    for k, (label, image) in enumerate(frames):
        row, column = divmod(k, columns)
        framed = image.copy()
        draw = ImageDraw.Draw(framed)
        draw.text((14, 12), f"{k + 1}. {label}", font=font, fill=(255, 255, 255), stroke_width=3, stroke_fill=(0, 0, 0))
        sheet.paste(framed, (column * width, row * height))
    sheet.save(path, quality=SHEET_QUALITY)
    return path


def save_clip(frames: list, path: Path) -> Path:
    """The frames as an animated WebP that loops, at the scene's speed."""
    frames[0].save(
        path,
        save_all=True,
        append_images=frames[1:],
        duration=round(1000 * CLIP_STEP / FPS),
        loop=0,
        quality=CLIP_QUALITY,
    )
    return path


def _print_report(kinds, message) -> None:
    """The cuts' reports, on the terminal the demo runs in."""
    print(f"blade_slice: {message}")


def print_summary(report: DemoReport) -> None:
    print("blade_slice demo")
    for k, (seconds, cut) in enumerate(zip(report.cut_seconds, report.objects_cut), 1):
        print(f"  cut {k}: {cut} object(s) in {seconds * 1e3:.0f} ms")
    print(f"  pieces at the end: {report.pieces}")
    for image in report.images:
        print(f"  rendered {image}")
    print(f"  rendered {report.sheet}")
    print(f"  rendered {report.clip} ({report.clip_frames} frames, {report.clip.stat().st_size // 1024} kB)")
    print(f"  saved {report.blend}")


def main(argv: list[str] | None = None) -> int:
    """Run the demo; 0 when done, 1 for a problem the user can fix (one line on stderr), 2 for a bad command line."""
    parser = argparse.ArgumentParser(
        prog=PROG, description="Build a scene, cut it in blade mode, simulate, render, save."
    )
    parser.add_argument(
        "--output",
        type=Path,
        default=Path("demo_output"),
        help="folder for the .blend, the PNGs and the clip (default demo_output)",
    )
    parser.add_argument(
        "--frames", type=int, default=DEFAULT_FRAMES, help=f"frames to simulate (default {DEFAULT_FRAMES})"
    )
    args = parser.parse_args(argv)
    with file_safety.interrupts_raise():
        try:
            with addon_registered():
                run_demo(args.output, frames=args.frames)
        except CommandError as error:
            print(f"{PROG}: error: {error}", file=sys.stderr)
            return EXIT_ERROR
        except KeyboardInterrupt as interrupt:
            print(f"{PROG}: interrupted", file=sys.stderr)
            return file_safety.exit_code(interrupt)
    return EXIT_OK


if __name__ == "__main__":
    # The files are written: skip the interpreter's teardown, in which bpy 4.2 can crash after rendering.
    compat.leave_without_teardown(main())
