"""``dockrl merge`` through the real CLI entry (click CliRunner)."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from dockrl.cli import app
from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import DatasetError
from tests.datasets.lerobot.test_merge import _write


def test_merge_directories_and_hub_refs_with_commit(tmp_path: Path) -> None:
    hub_dir = tmp_path / "hub"
    a = _write(tmp_path / "a", 0, [3], ["t"])
    b = _write(tmp_path / "b", 1, [2], ["u"])
    rev_b = Hub(hub_dir).commit("lab/b", b, message="b")
    args = ["merge", str(a), rev_b.spec, "--out", str(tmp_path / "m"), "--hub", str(hub_dir)]
    result = CliRunner().invoke(app, [*args, "--repo", "lab/all"])
    assert result.exit_code == 0, (result.output, result.exception)
    assert (
        "dataset: " in result.output and "(2 episodes, 5 frames from 2 datasets)" in result.output
    )
    reader = DatasetReader(tmp_path / "m")
    assert reader.tasks == ["t", "u"]
    assert reader.metadata["episodes"]["1"]["source_dataset"] == rev_b.spec
    rev = Hub(hub_dir).resolve("lab/all")
    assert rev.stage == "merge" and len(rev.parents) == 2
    assert f"revision: {rev.spec}" in result.output
    assert rev.inputs["input-1"] == rev_b.spec


def test_merge_error_is_one_line_exit_1(tmp_path: Path) -> None:
    a = _write(tmp_path / "a", 0, [3], ["t"])
    b = _write(tmp_path / "b", 1, [2], ["u"], fps=10)
    result = CliRunner().invoke(app, ["merge", str(a), str(b), "--out", str(tmp_path / "m")])
    assert result.exit_code == 1
    assert isinstance(result.exception, DatasetError)
    assert "fps: 10 differs from 5" in str(result.exception)
    assert not (tmp_path / "m").exists()
