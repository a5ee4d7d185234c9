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
