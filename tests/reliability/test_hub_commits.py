"""Hub commits are all-or-nothing, tags included; names are checked before any write.

The kill -9 probes (a commit killed after its objects, after its manifest, after
its refs' journal) are ``tests/datasets/hub/test_store.py::
test_kill_9_mid_commit_leaves_the_hub_consistent``; these are the refusals.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.cli import main
from dockrl.datasets.hub.store import Hub
from tests.datasets.hub.support import make_dataset


def one_line_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """stderr of ``dockrl ARGV``, which must exit 1 with exactly one line."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    lines = [x for x in err if "━" not in x]  # the progress display's last frame aside
    assert len(lines) == 1, lines
    return lines[0]


def hub_files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def test_a_refused_tag_moves_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    hub = tmp_path / "hub"
    ds = make_dataset(tmp_path / "ds")
    base = Hub(hub).commit("lab/a", ds, message="base", tags=["v1"])
    before = hub_files(hub)
    changed = make_dataset(tmp_path / "ds2", offset=1.0)
    commit = ["hub", "--hub", str(hub), "commit", str(changed), "--repo", "lab/a", "-m", "m"]
    line = one_line_error([*commit, "--tag", "x" * 300], capsys)
    assert line.startswith(f"dockrl: error: {'x' * 200}… (300 characters): tag: invalid name")
    assert "at most 100 characters" in line
    line = one_line_error([*commit, "--tag", "ok", "--tag", "bad/name"], capsys)
    assert "bad/name: tag: invalid name" in line
    assert hub_files(hub) == before  # not an object, not a manifest, no ref moved
    line = one_line_error([*commit, "--tag", "ok", "--tag", "v1"], capsys)  # v1 is taken
    assert line == f"dockrl: error: lab/a@v1: tag: already exists (on {base.short})"
    # found once the new revision's id is known: its objects are stored (gc frees
    # them), but no manifest is written and no ref moves
    assert [f for f in hub_files(hub) if not f.startswith("objects/")] == [
        f for f in before if not f.startswith("objects/")
    ]
    assert Hub(hub).branches("lab/a") == {"main": base.id}
    assert Hub(hub).tags("lab/a") == {"v1": base.id}


def test_over_long_repo_names_and_refs_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    hub = tmp_path / "hub"
    ds = make_dataset(tmp_path / "ds")
    Hub(hub).commit("lab/a", ds, message="base")
    before = hub_files(hub)
    long_repo = "lab/" + "r" * 300
    line = one_line_error(
        ["hub", "--hub", str(hub), "commit", str(ds), "--repo", long_repo, "-m", "m"], capsys
    )
    assert "(304 characters): repo: not of the form org/name" in line
    line = one_line_error(["hub", "--hub", str(hub), "show", "lab/a@" + "z" * 3000], capsys)
    assert "(3006 characters): revision: longer than 100 characters, no such ref" in line
    assert len(line) < 400  # the name is cut, not echoed whole
    line = one_line_error(["hub", "--hub", str(hub), "log", "lab/" + "n" * 3000], capsys)
    assert "repo: not of the form org/name" in line
    assert hub_files(hub) == before


def test_a_name_of_100_characters_is_fine(tmp_path: Path) -> None:
    hub = Hub(tmp_path / "hub")
    name = "t" * 100
    rev = hub.commit("o" * 100 + "/" + "n" * 100, make_dataset(tmp_path / "ds"), message="m",
                     branch=name, tags=[name])  # fmt: skip
    assert hub.resolve(f"{rev.repo}@{name}").id == rev.id
    assert hub.tags(rev.repo) == {name: rev.id} and hub.branches(rev.repo) == {name: rev.id}
