"""dev.py's type passes: one for each Blender the tests run on, each against that Blender's API types."""

import dev


def pins(env: str) -> dict[str, str]:
    """Package -> version of each pin in requirements/ENV.txt and the files it includes."""
    files = dev.requirement_files(dev.REQUIREMENTS / f"{env}.txt")
    lines = (line.partition("#")[0].strip() for path in files for line in path.read_text().splitlines())
    return dict(line.split("==") for line in lines if "==" in line)


def blender_of_stubs(env: str) -> str:
    stubs = [name for name in pins(env) if name.startswith("fake-bpy-module-")]
    assert len(stubs) == 1, f"{env} pins {stubs}"
    return stubs[0].removeprefix("fake-bpy-module-").replace("-", ".")


def test_each_tested_blender_has_a_type_pass_with_its_api_types():
    tested = {pins(env)["bpy"].rpartition(".")[0] for env in dev.TEST_RUNS if "bpy" in pins(env)}
    assert tested == {blender_of_stubs(env) for env in dev.LINT_RUNS}
    assert all(any(command[0] == "mypy" for command in commands) for commands in dev.LINT_RUNS.values())


def test_type_passes_run_one_mypy():
    assert len({(pins(env)["mypy"], pins(env)["numpy"]) for env in dev.LINT_RUNS}) == 1
