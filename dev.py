"""Developer commands for blade_slice. Needs only Python 3.11 and the package registries.

    python3.11 dev.py demo [ARGS]    run demo/blade_demo.py ARGS with bpy 5.0 (--output DIR, --frames N)
    python3.11 dev.py test [--env NAME] [PYTEST ARGS]
                                     lint (ruff check, ruff format --check, mypy on the
                                     package with Blender 5.0's API types, in .venvs/lint;
                                     mypy again with 4.2's, in .venvs/lint-4.2), then the
                                     tests in each virtual environment:
                                       core     numpy 2, no bpy    tests/core
                                       bpy-5.0  bpy 5.0.1          tests/blender
                                       bpy-4.2  bpy 4.2.23         tests/blender, but the slow
                                                                   process tests (one version is enough)
    python3.11 dev.py build          build the extension zip into dist/ and validate it
    python3.11 dev.py bench [SCRIPT] print issue 18's speed table (benchmarks/bench_speed.py), or run SCRIPTs,
                                     or every script in benchmarks/ with --all, with bpy 5.0

The virtual environments live in .venvs/NAME, pinned by requirements/NAME.txt
(pins shared by all are in requirements/common.txt, which each includes). Each
keeps a stamp holding the hash of its requirements files and is installed again
only when one of them changes or the environment no longer runs.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

ROOT = Path(__file__).resolve().parent
VENVS = ROOT / ".venvs"
REQUIREMENTS = ROOT / "requirements"
STAMP_NAME = "requirements.sha256"
CLONE_PTH = "blade_slice_clone.pth"  # puts the clone on the path of each environment
DEMO_ENV = "bpy-5.0"

# Virtual environment -> the test paths it runs.
TEST_RUNS = {
    "core": ("tests/core",),  # proves the core needs neither bpy nor numpy 1
    "bpy-5.0": ("tests/blender",),  # the core on numpy 1.26 is exercised through it; on numpy 2 by "core"
    "bpy-4.2": ("tests/blender",),  # the manifest promises Blender 4.2
}
# The bake's process tests (marked slow) test the command line and its processes, not a bpy API: one version
# runs them. Everything that touches a bpy API runs on 4.2 too.
ENV_PYTEST_ARGS = {"bpy-4.2": ("-m", "not slow")}
RUN_ORDER = ("bpy-5.0", "core", "bpy-4.2")  # longest first, so two at a time end together
PARALLEL_RUNS = 2  # the machine's cores
PYTEST_NO_TESTS_COLLECTED = 5
# Lint environment -> its commands, run from the repository root and configured in pyproject.toml. Each holds
# mypy with one Blender's API stubs, kept out of the test environments. Code that needs 4.4's slotted actions
# stands under `if SLOTTED_ACTIONS:` (compat.py), which 4.2 never runs; the 4.2 pass has a cache of its own,
# so that the two passes do not invalidate each other's.
LINT_RUNS = {
    "lint": (
        ("ruff", "check", "."),
        ("ruff", "format", "--check", "."),
        ("mypy",),
    ),
    "lint-4.2": (("mypy", "--always-false=SLOTTED_ACTIONS", "--cache-dir=.mypy_cache/lint-4.2"),),
}

ADDON_PACKAGE = "blade_slice"
# Top-level files the extension zip holds besides ADDON_PACKAGE/ ([build] in blender_manifest.toml).
EXTENSION_TOP_FILES = ("__init__.py", "blender_manifest.toml", "LICENSE", "README.md")


def run(command: list, **kwargs) -> int:
    """Run a command, echoing it first, and return its exit code."""
    command = [str(part) for part in command]
    print("+", " ".join(command), flush=True)
    return subprocess.run(command, **kwargs).returncode


def venv_runs(python: Path) -> bool:
    check = "import sys; sys.exit(sys.version_info[:2] != (3, 11))"
    return python.exists() and subprocess.run([python, "-c", check]).returncode == 0


def requirement_files(requirements: Path) -> list[Path]:
    """`requirements` and every file it includes with `-r`, in order."""
    files = [requirements]
    for line in requirements.read_text().splitlines():
        if line.strip().startswith("-r "):
            files += requirement_files(requirements.parent / line.strip()[3:].strip())
    return files


def ensure_venv(name: str) -> Path:
    """Return the Python of .venvs/NAME after creating or refreshing it to match requirements/NAME.txt."""
    venv = VENVS / name
    python = venv / "bin" / "python"
    requirements = REQUIREMENTS / f"{name}.txt"
    digest = hashlib.sha256(b"".join(path.read_bytes() for path in requirement_files(requirements))).hexdigest()
    stamp = venv / STAMP_NAME
    runs = venv_runs(python)
    if runs and stamp.exists() and stamp.read_text().strip() == digest:
        link_clone(python)
        return python
    print(f"dev.py: installing {requirements.relative_to(ROOT)} into {venv.relative_to(ROOT)}", flush=True)
    if not runs and run([sys.executable, "-m", "venv", "--clear", venv]):
        raise RuntimeError(f"could not create {venv}")
    stamp.unlink(missing_ok=True)  # an interrupted install must not look complete
    if run([python, "-m", "pip", "install", "--progress-bar", "off", "-r", requirements]):
        raise RuntimeError(f"could not install {requirements} into {venv}")
    stamp.write_text(digest + "\n")
    link_clone(python)
    return python


def link_clone(python: Path) -> None:
    """Put this clone on the environment's path (a .pth file), so `python -m blade_slice` runs from any folder."""
    site = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    pth = Path(site) / CLONE_PTH
    if not pth.exists() or pth.read_text().strip() != str(ROOT):
        pth.write_text(f"{ROOT}\n")


@dataclass(frozen=True)
class SuiteResult:
    env: str
    verdict: str  # "ok" or why not
    passed: int
    failed: int  # failures and errors
    skipped: int

    @property
    def ok(self) -> bool:
        return self.verdict == "ok"


def junit_counts(report: Path) -> tuple[int, int, int]:
    """(passed, failed, skipped) from a pytest junit-xml report; errors count as failed."""
    suite = ElementTree.parse(report).getroot()
    suite = suite if suite.tag == "testsuite" else suite.find("testsuite")
    tests, failures, errors, skipped = (int(suite.get(key, 0)) for key in ("tests", "failures", "errors", "skipped"))
    return tests - failures - errors - skipped, failures + errors, skipped


def run_tests(env: str, pytest_args: list[str]) -> SuiteResult:
    """Run pytest on TEST_RUNS[env] in that (existing) virtual environment; its output comes when it ends."""
    python = VENVS / env / "bin" / "python"
    with tempfile.TemporaryDirectory() as scratch:
        report, log = Path(scratch) / "junit.xml", Path(scratch) / "output.txt"
        with log.open("w") as output:
            command = [
                python,
                "-m",
                "pytest",
                *TEST_RUNS[env],
                *ENV_PYTEST_ARGS.get(env, ()),
                f"--junitxml={report}",
                *pytest_args,
            ]
            code = run(command, cwd=ROOT, stdout=output, stderr=subprocess.STDOUT)
        print(f"\n===== {env} =====\n{log.read_text()}", flush=True)
        counts = junit_counts(report) if report.exists() else (0, 0, 0)
    if code == 0:
        verdict = "ok"
    elif code == PYTEST_NO_TESTS_COLLECTED:  # a run that tests nothing proves nothing
        verdict = "FAILED: no tests collected"
    else:
        verdict = f"FAILED: pytest exit code {code}"
    return SuiteResult(env, verdict, *counts)


def lint() -> list[str]:
    """Run every lint command in its lint environment; returns the ones that failed, named by environment."""
    failed = []
    for env, commands in LINT_RUNS.items():
        tools = ensure_venv(env).parent
        failed += [
            f"{env}: {' '.join(command)}" for command in commands if run([tools / command[0], *command[1:]], cwd=ROOT)
        ]
    return failed


def command_test(args: argparse.Namespace, pytest_args: list[str]) -> int:
    lint_failures = [] if args.env else lint()
    envs = args.env or list(TEST_RUNS)
    for env in envs:  # one at a time: installs are not run side by side
        ensure_venv(env)
    # The environments run side by side, the longest first; each prints its output when it ends.
    with ThreadPoolExecutor(max_workers=PARALLEL_RUNS) as pool:
        futures = {env: pool.submit(run_tests, env, pytest_args) for env in sorted(envs, key=RUN_ORDER.index)}
        runs = [futures[env].result() for env in envs]
    print()
    for command in lint_failures:
        print(f"lint     {command}  FAILED")
    for result in runs:
        paths = " ".join(TEST_RUNS[result.env])
        counts = f"{result.passed} passed, {result.failed} failed, {result.skipped} skipped"
        print(f"{result.env:8} {paths:14} {counts}  {result.verdict}")
    totals = (sum(getattr(result, count) for result in runs) for count in ("passed", "failed", "skipped"))
    print("total: {} passed, {} failed, {} skipped".format(*totals))
    return 0 if all(result.ok for result in runs) and not lint_failures else 1


def command_demo(args: argparse.Namespace, demo_args: list[str]) -> int:
    python = ensure_venv(DEMO_ENV)
    return run([python, ROOT / "demo" / "blade_demo.py", *demo_args], cwd=ROOT)


def bench_scripts(args: argparse.Namespace) -> list[Path]:
    """The scripts `dev.py bench` runs: those named, every benchmark with --all, else the speed table."""
    if args.scripts:
        return args.scripts
    if args.all:
        return sorted(path for path in (ROOT / "benchmarks").glob("bench_*.py"))
    return [ROOT / "benchmarks" / "bench_speed.py"]


def command_bench(args: argparse.Namespace, extra: list[str]) -> int:
    scripts = bench_scripts(args)
    if not scripts:
        raise RuntimeError("no scripts in benchmarks/")
    python = ensure_venv(DEMO_ENV)
    failed = [script for script in scripts if run([python, script], cwd=ROOT)]
    for script in failed:
        print(f"dev.py: {script} failed", file=sys.stderr)
    return 1 if failed else 0


def blender_ext(bpy_dir: Path, subcommand: str, *args: object) -> None:
    """Run Blender's extension tool (shipped inside the bpy package at bpy_dir), checking tags too."""
    scripts = [path for path in bpy_dir.glob("*/scripts") if path.parent.name[0].isdigit()]
    if len(scripts) != 1:
        raise RuntimeError(f"expected one bpy/<version>/scripts folder in {bpy_dir}, found {len(scripts)}")
    tool = scripts[0] / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    tags = scripts[0] / "modules" / "_bpy_internal" / "extensions" / "tags.py"
    if run([sys.executable, tool, subcommand, f"--valid-tags={tags}", *args]):
        raise RuntimeError(f"blender_ext.py {subcommand} failed")


def expected_extension_files(source_dir: Path) -> set[str]:
    """The zip's names: the top-level files and every file of the add-on package but caches and dot-files."""
    package = (path.relative_to(source_dir) for path in (source_dir / ADDON_PACKAGE).rglob("*") if path.is_file())
    return set(EXTENSION_TOP_FILES) | {
        path.as_posix() for path in package if not any(p == "__pycache__" or p.startswith(".") for p in path.parts)
    }


def check_extension_files(zip_path: Path, source_dir: Path) -> None:
    with zipfile.ZipFile(zip_path) as archive:
        packed = set(archive.namelist())
    expected = expected_extension_files(source_dir)
    if packed != expected:
        raise RuntimeError(
            f"{zip_path.name}: missing {sorted(expected - packed)}, unexpected {sorted(packed - expected)}"
        )


def build_extension(bpy_dir: Path, output_dir: Path, source_dir: Path = ROOT) -> Path:
    """Build the extension zip of source_dir into output_dir with bpy's own tool, validate it, return its path."""
    manifest = tomllib.loads((source_dir / "blender_manifest.toml").read_text())
    zip_path = output_dir / f"{manifest['id']}-{manifest['version']}.zip"
    output_dir.mkdir(parents=True, exist_ok=True)
    blender_ext(bpy_dir, "build", "--source-dir", source_dir, "--output-dir", output_dir)
    try:
        blender_ext(bpy_dir, "validate", zip_path)
        check_extension_files(zip_path, source_dir)
    except RuntimeError:
        zip_path.unlink()  # a zip that failed validation must not look built
        raise
    return zip_path


def command_build(args: argparse.Namespace, extra: list[str]) -> int:
    python = ensure_venv(DEMO_ENV)
    bpy_dir = python.parent.parent / "lib" / "python3.11" / "site-packages" / "bpy"
    zip_path = build_extension(bpy_dir, ROOT / "dist")
    with zipfile.ZipFile(zip_path) as archive:
        print("\n".join(sorted(archive.namelist())))
    print(f"built and validated {zip_path.relative_to(ROOT)}")
    return 0


def parser() -> argparse.ArgumentParser:
    main = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = main.add_subparsers(dest="command", required=True)
    demo = commands.add_parser("demo", help="run demo/blade_demo.py with bpy 5.0; other arguments go to it")
    demo.set_defaults(run=command_demo, takes_extra=True)
    test = commands.add_parser(
        "test",
        help="run the tests in every environment; other arguments go to pytest",
        description="Other arguments go to every pytest run, e.g. -x or -k NAME.",
    )
    test.add_argument(
        "--env", action="append", choices=TEST_RUNS, help="run only this environment (repeatable; skips the lint)"
    )
    test.set_defaults(run=command_test, takes_extra=True)
    build = commands.add_parser("build", help="build the extension zip into dist/ and validate it")
    build.set_defaults(run=command_build, takes_extra=False)
    bench = commands.add_parser(
        "bench", help="run benchmark scripts with bpy 5.0 (default: bench_speed.py, issue 18's table)"
    )
    bench.add_argument("scripts", nargs="*", type=Path)
    bench.add_argument("--all", action="store_true", help="run every benchmarks/bench_*.py")
    bench.set_defaults(run=command_bench, takes_extra=False)
    return main


def main(argv: list[str] | None = None) -> int:
    command_line = parser()
    args, extra = command_line.parse_known_args(argv)
    extra = extra[1:] if extra[:1] == ["--"] else extra
    if extra and not args.takes_extra:
        command_line.error(f"unrecognized arguments: {' '.join(extra)}")
    if sys.version_info[:2] != (3, 11):
        command_line.error("needs Python 3.11, the only version bpy is built for")
    try:
        return args.run(args, extra)
    except RuntimeError as error:
        print(f"dev.py: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
