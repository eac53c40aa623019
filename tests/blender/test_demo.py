"""demo/blade_demo.py, which `python3.11 dev.py demo` (the README's first command) runs: once as a real process.

It must leave a .blend, PNG frames, a contact sheet and an animated clip; the
frames must show something (not blank) and show the cut (the props' part of
the picture changes between the first and the last frame); the .blend must
hold the fragments with their lineage, as many visible at the end as the
summary says. The pictures the README shows must stay light.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
PIL = pytest.importorskip("PIL", reason="the demo needs Pillow (requirements/bpy-5.0.txt)")
import bmesh  # noqa: E402  (only there with bpy)
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Vector  # noqa: E402
from PIL import Image, ImageSequence  # noqa: E402

from blade_slice.cut.fragments import CUTS_KEY, ROOT_KEY, SOURCE_KEY  # noqa: E402
from demo import blade_demo as demo  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "demo" / "blade_demo.py"
PROPS = {"Crate", "Bracket", "Ring", "Barrel", "Suzanne"}
CLOSED_PROPS = {"Crate", "Bracket", "Ring"}  # Suzanne has open eyes; the barrel is split at its UV seams
DEFAULT_FRAMES = demo.DEFAULT_FRAMES
CLIP_LIMIT = 1_500_000  # bytes: the README shows the clip
CLIP_SECONDS = 4.0  # at least
PICTURE_LIMIT = 200_000  # bytes: and the contact sheet
LABEL_ROWS = 48  # the contact sheet writes each frame's label over its top rows


pytestmark = pytest.mark.usefixtures("registered_addon")


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path]:
    output = tmp_path_factory.mktemp("demo")
    # as dev.py demo runs it, keeping any path the caller set
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH"))))}
    completed = subprocess.run(
        [sys.executable, SCRIPT, "--output", str(output)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-2000:]
    return completed, output


def pixels(path: Path) -> np.ndarray:
    """An image's RGBA pixels as (height, width, 4) floats, bottom row first."""
    image = bpy.data.images.load(str(path))
    try:
        width, height = image.size
        values = np.empty(width * height * 4, np.float32)
        image.pixels.foreach_get(values)
        return values.reshape(height, width, 4)
    finally:
        bpy.data.images.remove(image)


def frame_paths(output: Path) -> list[Path]:
    return sorted(output.glob("frame_*.png"))


# -- files and pictures -----------------------------------------------------------


def test_the_demo_writes_its_files(run):
    _, output = run
    expected = [f"frame_{f or DEFAULT_FRAMES:03d}.png" for _, f in demo.SHEET]
    assert [p.name for p in frame_paths(output)] == expected
    assert (output / "contact_sheet.jpg").is_file()
    assert (output / "blade_demo.webp").is_file()
    assert (output / "blade_demo.blend").is_file()


def test_the_frames_show_something_and_change(run):
    _, output = run
    frames = [pixels(path)[..., :3] for path in frame_paths(output)]
    for frame in frames:
        assert frame.shape == (demo.HEIGHT, demo.WIDTH, 3)
        assert frame.var() > 1e-3  # not one flat colour
    for earlier, later in zip(frames, frames[1:]):
        assert np.abs(later - earlier).max() > 0.1


def props_rectangle(scene) -> tuple[slice, slice]:
    """Rows and columns of the rendered frame that the props cover at frame 1."""
    corners = []
    for name in PROPS:
        obj = bpy.data.objects[name]
        for corner in obj.bound_box:
            corners.append(world_to_camera_view(scene, scene.camera, obj.matrix_world @ Vector(corner)))
    xy = np.array([(c.x, c.y) for c in corners]).clip(0.0, 1.0)
    columns = slice(int(xy[:, 0].min() * demo.WIDTH), int(np.ceil(xy[:, 0].max() * demo.WIDTH)))
    rows = slice(int(xy[:, 1].min() * demo.HEIGHT), int(np.ceil(xy[:, 1].max() * demo.HEIGHT)))
    return rows, columns


def test_the_last_frame_differs_from_the_first_where_the_props_were(run):
    _, output = run
    bpy.ops.wm.open_mainfile(filepath=str(output / "blade_demo.blend"), load_ui=False)
    scene = bpy.context.scene
    scene.frame_set(1)
    rows, columns = props_rectangle(scene)
    paths = frame_paths(output)
    first, last = pixels(paths[0])[rows, columns, :3], pixels(paths[-1])[rows, columns, :3]
    changed = np.abs(last - first).max(axis=2) > 0.05
    assert changed.mean() > 0.3  # the props fell apart: a good part of their picture changed (52 % seen)


def test_the_pictures_are_rgb(run):
    _, output = run
    for path in [*frame_paths(output), output / "contact_sheet.jpg"]:
        assert Image.open(path).mode == "RGB", path.name


def test_the_contact_sheet_holds_the_frames_in_order(run):
    _, output = run
    sheet = pixels(output / "contact_sheet.jpg")[..., :3]
    frames = [pixels(path)[..., :3] for path in frame_paths(output)]
    rows = -(-len(frames) // 2)
    assert sheet.shape == (rows * demo.HEIGHT, 2 * demo.WIDTH, 3)
    for k in range(len(frames)):
        row, column = divmod(k, 2)
        top = (rows - 1 - row) * demo.HEIGHT  # image rows run bottom up
        tile = sheet[top : top + demo.HEIGHT - LABEL_ROWS, column * demo.WIDTH : (column + 1) * demo.WIDTH]
        differences = [np.abs(tile - frame[: demo.HEIGHT - LABEL_ROWS]).mean() for frame in frames]
        # JPEG at quality 90 is off by about 0.9-1.3/255 on average; the nearest other frame by 4/255 or more
        assert differences[k] < 1.5 / 255 and np.argmin(differences) == k, differences


def clip_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as clip:
        return [np.asarray(frame.convert("RGB"), np.float32) / 255 for frame in ImageSequence.Iterator(clip)]


def test_the_clip_plays_every_second_frame_full_size_for_seconds_and_stays_small(run):
    _, output = run
    path = output / "blade_demo.webp"
    assert path.stat().st_size < CLIP_LIMIT
    with Image.open(path) as clip:
        assert clip.format == "WEBP" and clip.is_animated
        assert clip.info["loop"] == 0  # forever
        durations = []
        for frame in ImageSequence.Iterator(clip):
            frame.load()  # a WebP frame's duration is known once it is decoded
            durations.append(frame.info["duration"])
    assert sum(durations) >= 1000 * CLIP_SECONDS
    frames = clip_frames(path)
    assert len(frames) == len(range(1, DEFAULT_FRAMES + 1, demo.CLIP_STEP))
    assert {frame.shape for frame in frames} == {(demo.HEIGHT, demo.WIDTH, 3)}
    # the clip moves: from the first frame to the last, and from step to step while the pieces fly
    assert np.abs(frames[-1] - frames[0]).max() > 0.1
    assert sum(np.abs(later - earlier).max() > 0.05 for earlier, later in zip(frames, frames[1:])) > len(frames) // 2


def stroke_pixels(image: np.ndarray, start, end) -> np.ndarray:
    """The pixels along a stroke (strokes count rows from the bottom, images from the top)."""
    t = np.linspace(0.05, 0.95, 200)
    x = np.round(start[0] + t * (end[0] - start[0])).astype(int)
    y = np.round(start[1] + t * (end[1] - start[1])).astype(int)
    return image[demo.HEIGHT - 1 - y, x]


def blade_coloured(pixels: np.ndarray) -> np.ndarray:
    """Pixels in the blade's glow or core: bright in green and blue (the scene's colours never are both)."""
    return (pixels[:, 1] > 0.7) & (pixels[:, 2] > 0.8)


def test_the_blade_is_drawn_where_it_cuts_and_fades(run):
    _, output = run
    cut_frame, start, end = demo.STROKES[0]
    stroke = next(label for label, frame in demo.SHEET if frame == cut_frame)
    assert stroke == "the stroke"
    drawn = np.asarray(Image.open(output / f"frame_{cut_frame:03d}.png").convert("RGB"), np.float32) / 255
    before = np.asarray(Image.open(frame_paths(output)[0]).convert("RGB"), np.float32) / 255
    along, along_before = stroke_pixels(drawn, start, end), stroke_pixels(before, start, end)
    assert (blade_coloured(along)).mean() > 0.9  # bright cyan to white all along the stroke
    assert (blade_coloured(along_before)).mean() < 0.1
    clip = clip_frames(output / "blade_demo.webp")
    index = (cut_frame - 1) // demo.CLIP_STEP  # the clip frame of the cut (cut frames are odd: shown)
    assert (cut_frame - 1) % demo.CLIP_STEP == 0
    assert (
        stroke_pixels(clip[index], start, end).mean()
        > stroke_pixels(clip[index + demo.BLADE_FADE_FRAMES], start, end).mean()
    )


def test_the_readme_pictures_are_light():
    readme = (ROOT / "README.md").read_text()
    pictures = re.findall(r"!\[[^]]*\]\((docs/[^)]+)\)", readme)
    assert {Path(p).suffix for p in pictures} == {".jpg", ".webp"}, pictures
    for picture in map(ROOT.joinpath, pictures):
        with Image.open(picture) as image:
            animated = getattr(image, "is_animated", False)
            assert animated or image.mode == "RGB", picture.name  # (Pillow decodes every animated WebP to RGBA)
        assert picture.stat().st_size < (CLIP_LIMIT if animated else PICTURE_LIMIT), picture.name


# -- the saved scene --------------------------------------------------------------


def test_the_blend_holds_fragments_with_their_lineage(run):
    completed, output = run
    bpy.ops.wm.open_mainfile(filepath=str(output / "blade_demo.blend"), load_ui=False)
    fragments = [o for o in bpy.data.objects if CUTS_KEY in o]
    assert len(fragments) >= 6
    for fragment in fragments:
        assert fragment[ROOT_KEY] in PROPS
        source = bpy.data.objects[fragment[SOURCE_KEY]]  # sources stay in the file, hidden after their cut
        assert fragment[CUTS_KEY] == source.get(CUTS_KEY, 0) + 1
        assert source.get(ROOT_KEY, source.name) == fragment[ROOT_KEY]
        # every piece is a body from its cut on; one cut again is out of play from its next cut
        assert fragment.rigid_body is not None, fragment.name
        assert fragment.data.validate(verbose=True) is False
        if fragment[ROOT_KEY] in CLOSED_PROPS:
            bm = bmesh.new()
            bm.from_mesh(fragment.data)
            assert all(edge.is_manifold for edge in bm.edges)
            bm.free()
    assert {f[ROOT_KEY] for f in fragments} == PROPS  # the strokes cut every prop
    summary = re.search(r"pieces at the end: (\d+)", completed.stdout)
    assert summary, completed.stdout
    bpy.context.scene.frame_set(DEFAULT_FRAMES)  # visibility is keyed: no need to simulate
    visible = [f for f in fragments if f.visible_get()]
    assert len(visible) == int(summary.group(1))
    assert not any(bpy.data.objects[name].visible_get() for name in PROPS)  # every prop was replaced


def test_the_summary_names_the_cuts_and_files(run):
    completed, output = run
    cuts = re.findall(r"cut \d+: (\d+) object\(s\) in \d+ ms", completed.stdout)
    assert len(cuts) == len(demo.STROKES) and all(int(n) >= 1 for n in cuts)
    assert f"saved {output / 'blade_demo.blend'}" in completed.stdout


# -- fewer frames -------------------------------------------------------------------


def test_a_shorter_demo_renders_its_last_frame(tmp_path):
    frames = 24  # two strokes, no end of slow motion
    assert demo.main(["--output", str(tmp_path), "--frames", str(frames)]) == demo.EXIT_OK
    rendered = [p.name for p in frame_paths(tmp_path)]
    assert rendered == [f"frame_{f:03d}.png" for f in (4, 13, frames)]
    assert (tmp_path / "contact_sheet.jpg").is_file()
    assert len(clip_frames(tmp_path / "blade_demo.webp")) == len(range(1, frames + 1, demo.CLIP_STEP))


def test_no_frames_is_refused(tmp_path, capsys):
    assert demo.main(["--output", str(tmp_path), "--frames", "0"]) == demo.EXIT_ERROR
    assert capsys.readouterr().err.strip() == "blade_demo.py: error: --frames must be at least 1, got 0"
    assert not any(tmp_path.iterdir())
