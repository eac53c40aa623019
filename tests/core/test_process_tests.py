"""The process tests reach a bake's stages through the stage hook (pipeline/stages.py), never by sleeping."""

from pathlib import Path

PROCESS_TESTS = [
    Path(__file__).parents[1] / "blender" / name for name in ("test_bake_files.py", "test_bake_batch.py", "test_cli.py")
]


def test_no_process_test_sleeps_to_reach_a_stage():
    assert [
        line
        for path in PROCESS_TESTS
        for line in path.read_text().splitlines()
        if "sleep(" in line and "# polls an outcome" not in line
    ] == []
