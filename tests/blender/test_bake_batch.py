"""Baking folders of assets: worker processes, a failing asset among good ones, the report, --resume,
the same pieces as single-file bakes, and the commands a farm runs (generic queue and Flamenco).

The batch runs once per module (`batch_run`); the tests judge its outputs and its report.
"""

from __future__ import annotations

import io
import json
import os
import shlex
import shutil
import subprocess
import sys
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.core.mesh.transforms import transform_points  # noqa: E402
from blade_slice.cut.fragments import CUTS_KEY  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402
from blade_slice.pipeline import cli  # noqa: E402
from blade_slice.pipeline.bake_options import BakeOptions, asset_seed  # noqa: E402
from blade_slice.pipeline.batch import Asset, command  # noqa: E402
from tests.support.bake_command import ROOT, bake_command  # noqa: E402

FLAMENCO_JOB = ROOT / "docs" / "flamenco" / "blade_slice_bake.js"
PIECES = 4
SEED = 12
GOOD = {"ball.glb": "Ball", "crate.obj": "Crate", os.path.join("props", "ring.blend"): "Ring"}
BROKEN = "broken.fbx"


pytestmark = pytest.mark.usefixtures("registered_addon")


@pytest.fixture(scope="module")
def assets(tmp_path_factory) -> Path:
    """A folder: three good assets (one in a subfolder), one damaged file, and files that are not assets."""
    folder = tmp_path_factory.mktemp("assets")
    (folder / "props").mkdir()
    makers = {
        "ball.glb": (
            lambda: bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8),
            lambda path: bpy.ops.export_scene.gltf(filepath=path, export_format="GLB"),
        ),
        "crate.obj": (lambda: bpy.ops.mesh.primitive_cube_add(), lambda path: bpy.ops.wm.obj_export(filepath=path)),
        os.path.join("props", "ring.blend"): (
            lambda: bpy.ops.mesh.primitive_torus_add(major_segments=24, minor_segments=8),
            lambda path: bpy.ops.wm.save_as_mainfile(filepath=path, copy=True),
        ),
    }
    for name, (make, export) in makers.items():
        bpy.ops.wm.read_factory_settings(use_empty=True)
        make()
        bpy.context.object.name = GOOD[name]
        assert export(str(folder / name)) == {"FINISHED"}
    (folder / BROKEN).write_bytes(b"not an fbx file" * 20)
    (folder / "notes.txt").write_text("not an asset")
    (folder / ".hidden.glb").write_bytes((folder / "ball.glb").read_bytes())  # hidden files are skipped
    return folder


def batch(*arguments, capsys=None) -> tuple[int, list[str]]:
    code = cli.main(["bake", *map(str, arguments)])
    return code, capsys.readouterr().err.strip().splitlines() if capsys else []


@pytest.fixture(scope="module")
def batch_run(assets, tmp_path_factory) -> dict:
    """The folder baked with two jobs; the outputs folder, report and stderr lines."""
    out = tmp_path_factory.mktemp("batch") / "out"
    report = out.parent / "report.json"
    options = ["--recursive", "--jobs", 2, "--pieces", PIECES, "--seed", SEED, "--report", report]
    completed = subprocess.run(
        bake_command(assets, "-o", out, *options),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    return {
        "out": out,
        "code": completed.returncode,
        "stderr": completed.stderr.strip().splitlines(),
        "report": json.loads(report.read_text()),
    }


def piece_positions(path: Path) -> list[np.ndarray]:
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    pieces = sorted((o for o in bpy.data.objects if CUTS_KEY in o), key=lambda o: o.name)
    return [transform_points(np.array(o.matrix_world), mesh_io.read_mesh(o)[0].positions) for o in pieces]


def assert_same_pieces(a: Path, b: Path) -> None:
    first, second = piece_positions(a), piece_positions(b)
    assert len(first) == PIECES
    for x, y in zip(first, second, strict=True):
        np.testing.assert_array_equal(x, y)


def output_of(out: Path, name: str, suffix: str = ".blend") -> Path:
    return (out / name).with_suffix(suffix)


# -- one batch, judged ----------------------------------------------------------------------


@pytest.mark.slow
def test_a_failing_asset_does_not_stop_the_others(batch_run, assets):
    assert batch_run["code"] == cli.EXIT_ERROR  # one failed
    for name in GOOD:
        assert len(piece_positions(output_of(batch_run["out"], name))) == PIECES
    assert sorted(p.relative_to(batch_run["out"]).as_posix() for p in batch_run["out"].rglob("*")) == [
        "ball.blend",
        "crate.blend",
        "props",
        "props/ring.blend",
    ]  # nothing for the broken file, no temporary files


@pytest.mark.slow
def test_one_progress_line_per_asset_and_a_summary(batch_run, assets):
    *progress, summary = batch_run["stderr"]
    assert len(progress) == 4, batch_run["stderr"]
    assert [line.split("]")[0] for line in progress] == ["[1/4", "[2/4", "[3/4", "[4/4"]
    (failed,) = [line for line in progress if "failed" in line]
    assert f"failed      {BROKEN}: could not read {assets / BROKEN}" in failed  # named from the folder
    assert "s left)" in progress[0] and "left" not in progress[-1]
    assert summary.startswith("4 asset(s) in ") and summary.endswith("with 2 job(s): 3 baked, 0 up to date, 1 failed")


@pytest.mark.slow
def test_the_report_lists_every_asset(batch_run, assets):
    report = batch_run["report"]
    assert (report["jobs"], report["baked"], report["failed"], report["up_to_date"]) == (2, 3, 1, 0)
    entries = {Path(entry["input"]).relative_to(assets).as_posix(): entry for entry in report["assets"]}
    assert sorted(entries) == ["ball.glb", "broken.fbx", "crate.obj", "props/ring.blend"]
    for name, entry in entries.items():
        assert entry["output"] == str(output_of(batch_run["out"], name))
        assert entry["seconds"] > 0
        if name == BROKEN:
            assert entry["status"] == "failed" and entry["pieces"] == 0
            assert entry["error"].startswith(f"could not read {assets / BROKEN}")
            continue
        assert entry["status"] == "baked" and entry["error"] is None and entry["pieces"] == PIECES
        # Launch to exit = Blender's start-up + the bake itself + shutting down.
        assert 0 < entry["startup_seconds"] and 0 < entry["bake_seconds"]
        assert entry["startup_seconds"] + entry["bake_seconds"] <= entry["seconds"]
        assert datetime.fromisoformat(entry["started_at"]).utcoffset() == timedelta(0)  # ISO 8601, in UTC
    assert report["mean_startup_seconds"] > 0


@pytest.mark.slow
def test_batch_pieces_are_the_pieces_of_each_file_baked_alone(batch_run, assets, tmp_path):
    for name in GOOD:
        alone = tmp_path / f"{Path(name).stem}.blend"
        assert (
            cli.main(
                ["bake", str(assets / name), "-o", str(alone), "--pieces", str(PIECES), "--seed", str(SEED)]
                + ["--seed-name", Path(name).as_posix(), "--quiet"]
            )
            == cli.EXIT_OK
        )
        assert_same_pieces(output_of(batch_run["out"], name), alone)


@pytest.mark.slow
def test_each_asset_gets_its_own_seed(batch_run):
    seeds = [entry["seed"] for entry in batch_run["report"]["assets"] if entry["status"] == "baked"]
    assert len(set(seeds)) == len(seeds) == 3


# -- existing outputs -------------------------------------------------------------------------


def copy_outputs(batch_run, tmp_path) -> Path:
    out = tmp_path / "out"
    shutil.copytree(batch_run["out"], out)
    return out


@pytest.mark.slow
def test_existing_outputs_are_kept_without_overwrite(batch_run, assets, tmp_path, capsys):
    out = copy_outputs(batch_run, tmp_path)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*.blend")}
    code, lines = batch(assets, "-o", out, "--recursive", "--pieces", PIECES, "--seed", SEED, capsys=capsys)
    assert code == cli.EXIT_ERROR
    assert sum("already exists; pass --overwrite" in line for line in lines) == 3
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.blend")} == before


@pytest.mark.slow
def test_resume_bakes_only_what_is_missing_or_out_of_date(batch_run, assets, tmp_path, capsys):
    out = copy_outputs(batch_run, tmp_path)
    kept, stale = output_of(out, "ball.glb"), output_of(out, "crate.obj")
    kept_time = kept.stat().st_mtime_ns
    os.utime(stale, ns=(1, 1))  # older than its input
    report = tmp_path / "report.json"
    code, _ = batch(
        assets,
        "-o",
        out,
        "--recursive",
        "--pieces",
        PIECES,
        "--seed",
        SEED,
        "--resume",
        "--report",
        report,
        capsys=capsys,
    )
    assert code == cli.EXIT_ERROR  # the broken file is tried again, and fails again
    entries = json.loads(report.read_text())["assets"]
    statuses = {Path(e["input"]).name: e["status"] for e in entries}
    assert statuses == {"ball.glb": "up to date", "ring.blend": "up to date", "crate.obj": "baked", BROKEN: "failed"}
    assert [e["pieces"] for e in entries if e["status"] != "failed"] == [PIECES] * 3  # read from the outputs' mark
    assert kept.stat().st_mtime_ns == kept_time
    assert stale.stat().st_mtime_ns > 1
    assert_same_pieces(stale, output_of(batch_run["out"], "crate.obj"))


@pytest.mark.slow
def test_a_terminal_shows_a_progress_bar_below_the_lines(batch_run, assets, tmp_path, monkeypatch):
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    out = copy_outputs(batch_run, tmp_path)
    monkeypatch.setattr(sys, "stderr", Terminal())
    assert cli.main(["bake", str(assets), "-o", str(out), "--recursive", "--resume", "--glob", "*.glb"]) == 0
    text = sys.stderr.getvalue()
    assert text.startswith("\rassets: [" + "." * 30 + "] 0/1 assets")
    assert "\r\033[K[1/1] up to date  ball.glb -> ball.blend\n" in text
    assert "\rassets: [" + "#" * 30 + "] 1/1 assets\n1 asset(s) in " in text


# -- where outputs go ---------------------------------------------------------------------------


def test_two_inputs_that_would_write_one_output_are_refused_before_any_work(tmp_path, assets, capsys):
    shutil.copy(assets / "ball.glb", tmp_path / "crate.glb")
    code, lines = batch(assets / "crate.obj", tmp_path / "crate.glb", "-o", tmp_path / "out", capsys=capsys)
    assert code == cli.EXIT_ERROR and len(lines) == 1
    assert "would both be baked to" in lines[0]
    assert not (tmp_path / "out").exists()


def test_an_output_folder_that_is_a_file_is_refused(tmp_path, assets, capsys):
    (tmp_path / "out").write_text("a file")
    code, lines = batch(assets, "-o", tmp_path / "out", capsys=capsys)
    assert code == cli.EXIT_ERROR and lines == [
        f"python -m blade_slice bake: error: output {tmp_path / 'out'} must be a folder when baking several assets"
    ]


def test_glob_and_recursive_choose_the_assets(assets, tmp_path, capsys):
    code, _ = batch(assets, "-o", tmp_path / "out", "--glob", "*.blend", "--list-commands", capsys=capsys)
    assert code == cli.EXIT_ERROR  # no .blend at the top level
    listed = []
    for arguments in (("--recursive", "--glob", "*.blend"), ("--glob", "*.glb"), ()):
        assert cli.main(["bake", str(assets), "-o", str(tmp_path / "out"), *arguments, "--list-commands"]) == 0
        listed.append([Path(shlex.split(line)[-1]).name for line in capsys.readouterr().out.splitlines()])
    assert listed == [["ring.blend"], ["ball.glb"], ["ball.glb", "broken.fbx", "crate.obj"]]


@pytest.mark.slow
def test_outputs_inside_the_input_folder_are_not_taken_for_inputs(batch_run, assets, tmp_path, capsys):
    folder = tmp_path / "assets"
    shutil.copytree(assets, folder)
    shutil.copytree(batch_run["out"], folder / "fractured")
    assert (
        cli.main(
            ["bake", str(folder), "-o", str(folder / "fractured"), "--recursive", "--list-commands", "--overwrite"]
        )
        == cli.EXIT_OK
    )
    inputs = [Path(shlex.split(line)[-1]) for line in capsys.readouterr().out.splitlines()]
    assert sorted(p.relative_to(folder).as_posix() for p in inputs) == [
        "ball.glb",
        "broken.fbx",
        "crate.obj",
        "props/ring.blend",
    ]


# -- farms ----------------------------------------------------------------------------------


def listed_commands(assets: Path, out: Path, *extra) -> list[str]:
    completed = subprocess.run(
        bake_command(assets, "-o", out, "--recursive", "--pieces", PIECES, "--seed", SEED, *extra, "--list-commands"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert completed.returncode == 0, completed.stderr
    return completed.stdout.splitlines()


@pytest.mark.slow
def test_listed_commands_run_one_by_one_bake_what_the_batch_bakes(batch_run, assets, tmp_path):
    """What a generic queue does: run each line on its own (here, one after another)."""
    out = tmp_path / "out"
    lines = listed_commands(assets, out)
    assert len(lines) == 4
    codes = {}
    for line in lines:
        completed = subprocess.run(line, shell=True, cwd=ROOT, capture_output=True, text=True, timeout=300)
        codes[Path(shlex.split(line)[-1]).name] = completed.returncode
    assert codes == {"ball.glb": 0, "crate.obj": 0, "ring.blend": 0, BROKEN: 1}
    for name in GOOD:
        assert_same_pieces(output_of(out, name), output_of(batch_run["out"], name))


NODE = shutil.which("node")


def compile_flamenco_job(settings: dict) -> list[dict]:
    """Run the job type's compileJob() under node with stand-ins for Flamenco's `author` and `job`."""
    harness = r"""
const fs = require("fs");
const author = {
  Task: (name, type) => ({ name, type, commands: [], addCommand(command) { this.commands.push(command); } }),
  Command: (type, parameters) => ({ type, parameters }),
};
const job = { settings: JSON.parse(process.argv[2]), tasks: [], addTask(task) { this.tasks.push(task); } };
const script = fs.readFileSync(process.argv[1], "utf8") + "\nreturn { JOB_TYPE, compileJob };";
const { JOB_TYPE, compileJob } = new Function("author", script)(author);
const defaults = Object.fromEntries(JOB_TYPE.settings.filter((s) => "default" in s).map((s) => [s.key, s.default]));
job.settings = Object.assign(defaults, job.settings);
compileJob(job);
console.log(JSON.stringify(job.tasks));
"""
    completed = subprocess.run(
        [NODE, "-e", harness, FLAMENCO_JOB, json.dumps(settings)], capture_output=True, text=True, timeout=60
    )
    assert completed.returncode == 0, completed.stderr
    return json.loads(completed.stdout)


def parsed(arguments: list[str]):
    return vars(cli.build_parser().parse_args(arguments))


@pytest.mark.slow
@pytest.mark.skipif(NODE is None, reason="node runs the Flamenco job type script")
def test_the_flamenco_job_runs_the_listed_commands(batch_run, assets, tmp_path):
    """Flamenco itself cannot run here; its job script's commands are compared with `--list-commands` and run."""
    out = tmp_path / "out"
    names = sorted(p.relative_to(assets).as_posix() for p in [*map(assets.joinpath, GOOD), assets / BROKEN])
    tasks = compile_flamenco_job(
        {"input_dir": str(assets), "assets": ";".join(names), "output_dir": str(out), "pieces": PIECES, "seed": SEED}
    )
    assert [task["type"] for task in tasks] == ["blender"] * 4
    commands = [task["commands"][0] for task in tasks]
    assert {(c["type"], c["parameters"]["exe"]) for c in commands} == {("exec", "{blender}")}
    flamenco = [c["parameters"]["args"] for c in commands]
    assert {tuple(args[:4]) for args in flamenco} == {("--background", "--command", "blade_slice", "bake")}

    listed = [shlex.split(line)[3:] for line in listed_commands(assets, out, "--resume")]  # after `python -m X`
    assert sorted(map(parsed, listed), key=str) == sorted((parsed(args[3:]) for args in flamenco), key=str)

    # `{blender}` stands in for a Blender with the extension installed: the same callback `-c blade_slice` calls.
    blender = tmp_path / "blender"
    blender.write_text(f"""#!{sys.executable}
import sys
assert sys.argv[1:4] == ["--background", "--command", "blade_slice"], sys.argv
sys.path.insert(0, {str(ROOT)!r})
import bpy, blade_slice
blade_slice.register()
from blade_slice.pipeline.cli_command import execute
code = execute(sys.argv[4:])
blade_slice.unregister()  # as Blender does on quitting
sys.exit(code)
""")
    blender.chmod(0o755)
    ball = next(args for args in flamenco if args[-1].endswith("ball.glb"))
    completed = subprocess.run([blender, *ball], capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert_same_pieces(output_of(out, "ball.glb"), output_of(batch_run["out"], "ball.glb"))
    completed = subprocess.run([blender, *ball], capture_output=True, text=True, timeout=300)  # re-queued: resumes
    assert completed.returncode == 0 and "is up to date" in completed.stderr


@pytest.mark.skipif(NODE is None, reason="node runs the Flamenco job type script")
def test_the_flamenco_job_passes_every_fracture_setting_and_paths_that_start_with_a_dash():
    """Each setting reaches the command as the batch would pass it, and `-in/-a.obj` stays an input path."""
    settings = {"input_dir": "-in", "assets": "-a.obj", "output_dir": "-out", "pieces": 9, "seed": 3}
    settings |= {"pattern": "voronoi", "source": "verts", "recursion": 1, "margin": 0.002, "glue": 5.0}
    settings |= {"passive": True, "physics": True, "ground": False, "resume": False}
    (task,) = compile_flamenco_job(settings)
    arguments = task["commands"][0]["parameters"]["args"][3:]
    options = BakeOptions(
        pieces=9,
        seed=3,
        passive=True,
        ground=False,
        pattern="voronoi",
        source="verts",
        recursion=1,
        margin=0.002,
        glue=5.0,
    )
    asset = Asset(Path("-in/-a.obj"), Path("-out/-a.blend"), seed_name="-a.obj")
    expected = command(asset, options, prefix=[])
    ours, theirs = parsed(arguments), parsed(expected)
    assert ours.pop("inputs") == ["-in/-a.obj"] and ours.pop("output") == "-out/-a.blend"
    theirs.pop("inputs"), theirs.pop("output")  # the batch's paths are absolute
    assert ours == theirs


# -- odd names, links and earlier outputs (issue 20) -------------------------------------------


def listed(capsys, *arguments) -> tuple[list[str], list[str]]:
    """`--list-commands`: (the lines, the notes)."""
    assert cli.main(["bake", *map(str, arguments), "--list-commands"]) == cli.EXIT_OK
    captured = capsys.readouterr()
    return captured.out.splitlines(), [line for line in captured.err.splitlines() if line.startswith("note: ")]


def test_a_batch_leaves_out_the_files_a_bake_wrote_with_a_note(assets, tmp_path, capsys):
    folder = tmp_path / "assets"
    folder.mkdir()
    shutil.copy(assets / "crate.obj", folder)
    baked = folder / "crate_pieces.blend"
    assert cli.main(["bake", str(folder / "crate.obj"), "-o", str(baked), "--pieces", "3", "--quiet"]) == 0
    lines, notes = listed(capsys, folder, "-o", tmp_path / "out")
    assert [Path(shlex.split(line)[-1]).name for line in lines] == ["crate.obj"]
    assert notes == [f"note: {baked} is the output of a bake (it carries the bake's mark); left out"]


def test_recursive_follows_symlinked_folders_once_and_notes_a_loop(assets, tmp_path, capsys):
    folder, shared = tmp_path / "assets", tmp_path / "shared"
    folder.mkdir()
    shared.mkdir()
    shutil.copy(assets / "crate.obj", shared)
    (folder / "linked").symlink_to(shared)
    (shared / "back").symlink_to(folder)  # a loop
    lines, notes = listed(capsys, folder, "-o", tmp_path / "out", "--recursive")
    assert [shlex.split(line)[-1] for line in lines] == [str(folder / "linked" / "crate.obj")]
    assert notes == [
        f"note: {folder / 'linked' / 'back'} leads to {folder.resolve()}, which was searched already; skipped"
    ]


def test_listed_commands_have_absolute_paths_and_one_line_each(assets, tmp_path, capsys, monkeypatch):
    folder = tmp_path / "assets"
    folder.mkdir()
    for name in ("-dash.obj", "new\nline.obj"):
        shutil.copy(assets / "crate.obj", folder / name)
    monkeypatch.chdir(tmp_path)
    lines, _ = listed(capsys, "assets", "-o", "out", "--object=-Crate")
    assert len(lines) == 2
    for line in lines:
        arguments = shlex.split(line.replace("$'", "'"))  # shlex does not know $'...'
        assert "--object=-Crate" in arguments and arguments[-2] == "--"
        assert Path(arguments[-1].replace("\\x0a", "\n")).is_absolute()
    (newline,) = [line for line in lines if "$'" in line]
    assert "new\\x0aline.obj" in newline


@pytest.mark.slow
def test_odd_file_and_object_names_bake_in_workers(assets, tmp_path):
    """A file called `-dash.obj`, one with a newline, an object called `-Crate`: each worker gets them whole."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    bpy.context.object.name = "-Crate"
    folder = tmp_path / "assets"
    folder.mkdir()
    for name in ("-dash.obj", "new\nline.obj"):
        assert bpy.ops.wm.obj_export(filepath=str(folder / name)) == {"FINISHED"}
    out = tmp_path / "out"
    code = cli.main(["bake", str(folder), "-o", str(out), "--object=-Crate", "--pieces", "3", "--jobs", "2", "--quiet"])
    assert code == cli.EXIT_OK
    assert sorted(p.name for p in out.iterdir()) == ["-dash.blend", "new\nline.blend"]
    listed_line = subprocess.run(
        bake_command(folder, "-o", tmp_path / "again", "--object=-Crate", "--pieces", 3, "--list-commands"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    ).stdout.splitlines()
    (newline,) = [line for line in listed_line if "$'" in line]
    completed = subprocess.run(["bash", "-c", newline], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert (tmp_path / "again" / "new\nline.blend").is_file()


def test_equal_file_names_in_two_folders_get_their_own_seeds(assets, tmp_path, capsys):
    """The seed comes from the path relative to the folder given, not from the file name alone."""
    folder = tmp_path / "assets"
    for sub in ("a", "b"):
        (folder / sub).mkdir(parents=True)
        shutil.copy(assets / "crate.obj", folder / sub / "crate.obj")
    lines, _ = listed(capsys, folder, "-o", tmp_path / "out", "--recursive")
    names = [next(a for a in shlex.split(line) if a.startswith("--seed-name=")) for line in lines]
    assert names == ["--seed-name=a/crate.obj", "--seed-name=b/crate.obj"]
    assert asset_seed("a/crate.obj", 0) != asset_seed("b/crate.obj", 0)
