"""CLI tests of ``dockrl view`` (click CliRunner; the page itself: tests/viewer)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from dockrl.cli import app, main
from dockrl.datasets.hub.store import Hub
from tests.viewer.support import embedded, rich_dataset, tree_files


def test_view_writes_beside_the_dataset_and_prints_how_to_open_it(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    before = tree_files(root)
    result = CliRunner().invoke(app, ["view", str(root), "--episodes", "0,2"])
    assert result.exit_code == 0, result.output
    index = tmp_path / "ds.view/index.html"
    assert f"viewer: {index} (2 episodes)" in result.output
    assert f"open:   {index.resolve().as_uri()}" in result.output
    assert [e["index"] for e in embedded(index)["dockrl-dataset"]["episodes"]] == [0, 2]
    assert tree_files(root) == before  # the input is never modified


def test_view_a_hub_ref_with_hub_after_the_subcommand(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    Hub(tmp_path / "hub").commit("lab/v", root, message="m")
    out = tmp_path / "v"
    args = ["view", "lab/v", "--hub", str(tmp_path / "hub"), "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "3 video file(s) copied" in result.output
    assert embedded(out / "index.html")["dockrl-dataset"]["hub"]["repo"] == "lab/v"


def test_view_bad_input_is_one_line_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = rich_dataset(tmp_path / "ds")
    with pytest.raises(SystemExit) as exc:
        main(["view", str(root), "--episodes", "7"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err == "dockrl: error: episodes: episode 7: out of range 0..2\n"
    with pytest.raises(SystemExit) as exc:
        main(["view", str(root), "--episodes", "1,x"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err == "dockrl: error: --episodes: 'x' is not an episode index (like 0,3,5 or 2-4)\n"
