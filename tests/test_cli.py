"""Tests of dockrl.cli: the lazy command table, one-line errors and exit codes."""

from __future__ import annotations

import sys

import pytest
from click.testing import CliRunner

from dockrl import cli
from dockrl.errors import DockrlError


def test_every_registered_command_resolves_and_help_imports_nothing_heavy() -> None:
    res = CliRunner().invoke(cli.app, ["--help"])
    assert res.exit_code == 0
    for name, (_, _, short) in cli.SUBCOMMANDS.items():
        assert name in res.output and short[:30] in res.output
        command = cli.app.get_command(None, name)  # type: ignore[arg-type]
        assert command is not None and command.name == name
    assert cli.app.get_command(None, "nope") is None  # type: ignore[arg-type]


def test_help_does_not_import_the_simulator() -> None:
    import subprocess

    code = (
        "import sys; from click.testing import CliRunner; from dockrl import cli; "
        "CliRunner().invoke(cli.app, ['--help']); "
        "print([m for m in ('pybullet', 'cv2', 'av', 'pyarrow') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_dockrl_error_is_one_line_on_stderr_and_exit_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def boom(*_a: object, **_k: object) -> None:
        raise DockrlError("x.toml: field: bad")

    monkeypatch.setattr(cli.app, "main", boom)
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "x.toml"])
    assert exc.value.code == 1
    assert capsys.readouterr().err == "dockrl: error: x.toml: field: bad\n"


def test_ctrl_c_exits_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupt(*_a: object, **_k: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.app, "main", interrupt)
    with pytest.raises(SystemExit) as exc:
        cli.main([])
    assert exc.value.code == 130 and capsys.readouterr().err == "dockrl: interrupted\n"


def test_a_usage_error_keeps_clicks_exit_code(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["train"])  # DATASET and --out missing
    assert exc.value.code == 2
    assert "Missing argument" in capsys.readouterr().err
