"""README and docs, kept honest where a machine can: every ``dockrl ...`` line parses
against the real CLI, every relative link resolves, and every documented command given
a wrong argument fails with one line on stderr and exit code 1 or 2 (no traceback)."""

from __future__ import annotations

from pathlib import Path

import click
import pytest

from dockrl.cli import main
from tests.docs_commands import (
    ROOT,
    anchors,
    command_lines,
    doc_files,
    relative_links,
    resolve,
)


def _all_lines() -> list:
    return [c for p in doc_files() for c in command_lines(p)]


def test_readme_and_docs_have_command_lines() -> None:
    lines = _all_lines()
    readme = [c for c in lines if c.path.name == "README.md"]
    assert len(readme) >= 10
    tour = [c.text.split()[1] for c in readme]
    for stage in ("inspect", "ingest", "view", "discretize", "train", "evaluate", "refine", "hub"):
        assert stage in tour, stage


def test_readme_is_a_front_page_not_a_benchmark_log() -> None:
    readme = ROOT / "README.md"
    assert len(readme.read_text(encoding="utf-8")) <= 12_000
    assert (ROOT / "docs" / "index.md").is_file() and (ROOT / "docs" / "benchmarks.md").is_file()


def test_every_documented_command_line_parses_against_the_cli() -> None:
    bad = []
    for c in _all_lines():
        if "<" in c.text.split()[1] if len(c.text.split()) > 1 else False:
            continue  # "dockrl <stage> --help": a placeholder for any stage
        try:
            resolve(c.text)
        except AssertionError as err:
            bad.append(f"{c.where}\n    -> {err}")
    assert bad == [], "\n".join(bad)


def test_every_relative_link_resolves() -> None:
    missing = []
    for path in doc_files():
        for line, target in relative_links(path):
            file_part, _, anchor = target.partition("#")
            dest = (path.parent / file_part).resolve()
            if not dest.exists():
                missing.append(f"{path.relative_to(ROOT)}:{line}: {target}")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                missing.append(f"{path.relative_to(ROOT)}:{line}: {target} (no such heading)")
    assert missing == []


def _paths() -> list[list[str]]:
    seen: dict[tuple[str, ...], None] = {}
    for c in _all_lines():
        try:
            names, cmd, _ = resolve(c.text)
        except AssertionError:
            continue
        if names and not isinstance(cmd, click.Group):
            seen[tuple(names)] = None
    return [list(p) for p in seen]


def _one_line_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """(exit code, stderr) of ``dockrl ARGV``; an escaping exception is a traceback."""
    try:
        main(argv)
    except SystemExit as exc:
        err = capsys.readouterr().err
        return (exc.code if isinstance(exc.code, int) else 1), err
    except Exception as exc:  # what a user would see as a traceback
        capsys.readouterr()
        return -1, f"Traceback: {type(exc).__name__}: {exc}\n"
    return 0, capsys.readouterr().err


def test_every_documented_command_with_a_wrong_argument_fails_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DOCKRL_HUB", str(tmp_path / "hub"))
    not_a_dir = tmp_path / "a-file"
    not_a_dir.write_text("not a directory")
    bad_path = str(not_a_dir / "x")
    paths = _paths()
    assert len(paths) >= 8
    failures = []
    for names in paths:
        code, err = _one_line_error([*names, "--no-such-option"], capsys)
        if code != 2 or err.count("\n") != 1 or "No such option" not in err:
            failures.append(f"dockrl {' '.join(names)} --no-such-option: exit {code}: {err!r}")
        from dockrl.cli import app

        cmd = app
        for name in names:
            cmd = cmd.get_command(click.Context(cmd), name)  # type: ignore[union-attr, assignment]
        args = [p for p in cmd.params if isinstance(p, click.Argument) and p.required]
        if not args:
            continue
        argv = [*names, *[bad_path] * len(args)]
        for p in cmd.params:
            if isinstance(p, click.Option) and p.required:
                argv += [
                    p.opts[0],
                    p.type.choices[0] if isinstance(p.type, click.Choice) else bad_path,
                ]
        code, err = _one_line_error(argv, capsys)
        if code not in (1, 2) or err.count("\n") != 1 or "Traceback" in err:
            failures.append(f"dockrl {' '.join(argv)}: exit {code}: {err!r}")
    assert failures == [], "\n".join(failures)


def test_anchors_follow_githubs_slugs() -> None:
    got = anchors(ROOT / "docs" / "benchmarks.md")
    assert {"dockrl-demo", "benchingestpy", "benchrefine_targetingpy"} <= got
    assert "what-dockrl-is" in anchors(ROOT / "README.md")
