from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from click.testing import CliRunner

from dockrl.cli import app
from dockrl.pipeline.run import runner as R


def _touch(ctx: R.StageContext, inputs: list[Path], params: dict[str, Any], out: Path) -> dict:
    out.mkdir()
    (out / "v.txt").write_text(str(params.get("v", 0)))
    return {"v": params.get("v", 0)}


def test_run_dry_run_then_run_then_cached(tmp_path: Path, monkeypatch) -> None:
    R.register_stage("touch", R.StageKind(fn=_touch))
    try:
        pipe = tmp_path / "p.toml"
        pipe.write_text(
            '[pipeline]\nname="t"\nworkdir="w"\n[[stage]]\nname="a"\nkind="touch"\nv=3\n'
        )
        monkeypatch.chdir(tmp_path)
        runner = CliRunner()
        res = runner.invoke(app, ["run", str(pipe), "--dry-run"], catch_exceptions=False)
        assert res.exit_code == 0 and "planned" in res.output
        assert not (tmp_path / "w" / "a").exists()
        res = runner.invoke(app, ["run", str(pipe)], catch_exceptions=False)
        assert res.exit_code == 0 and "ran" in res.output
        assert (tmp_path / "w" / "a" / "v.txt").read_text() == "3"
        state = json.loads((tmp_path / "w" / R.STATE_FILE).read_text())
        assert state["stages"]["a"]["summary"] == {"v": 3}
        res = runner.invoke(app, ["run", str(pipe)], catch_exceptions=False)
        assert "cached" in res.output
        res = runner.invoke(app, ["run", str(pipe), "--force", "a"], catch_exceptions=False)
        assert "ran" in res.output
    finally:
        R.STAGE_KINDS.pop("touch", None)


def test_run_missing_file_is_one_line_error(tmp_path: Path, capsys) -> None:
    import pytest

    from dockrl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["run", str(tmp_path / "nope.toml")])
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"dockrl: error: {tmp_path / 'nope.toml'}: no such pipeline file"]


def test_stage_table_never_crops_output_paths() -> None:
    import io

    from rich.console import Console

    from dockrl.commands.run import print_outcomes

    deep = Path("/data/experiments/2026-12-15/a-rather-long-run-name/run/policy-gaussian-final")
    outcomes = [
        R.StageOutcome("policy-gaussian-final", "train", "ran", "k", deep, 1.25, "ab" * 32),
        R.StageOutcome("ingested", "ingest", "cached", "k", deep.parent / "ingested"),
    ]
    for width in (40, 60, 80, 200):
        buf = io.StringIO()
        print_outcomes(Console(file=buf, width=width), outcomes, "t")
        text = buf.getvalue()
        assert str(deep) in text and str(deep.parent / "ingested") in text, (width, text)
        assert "…" not in text
        assert "policy-gaussian-final" in text.replace("\n", "").replace("│", "").replace(" ", "")
    buf = io.StringIO()
    print_outcomes(Console(file=buf, width=200), outcomes, "t")
    assert buf.getvalue().count(str(deep)) == 1  # wide: inside the table, listed once


def test_run_force_of_an_unknown_stage_names_the_flag(tmp_path: Path, capsys) -> None:
    import pytest

    from dockrl.cli import main

    pipe = tmp_path / "p.toml"
    pipe.write_text('[pipeline]\nname="t"\nworkdir="w"\n[[stage]]\nname="a"\nkind="teleop-sim"\n')
    with pytest.raises(SystemExit) as exc:
        main(["run", str(pipe), "--force", "zz"])
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"dockrl: error: force: no stage named zz in {pipe}"]
    assert not (tmp_path / "w").exists()  # refused before any stage ran
