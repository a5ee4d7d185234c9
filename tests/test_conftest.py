"""Tests of tests/conftest.py's corpus lookup: no path of one machine, the repository's
ancestors searched for ``shared/real-recordings`` (a folder holding SOURCES.md)."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import find_corpus


def _corpus(at: Path) -> Path:
    at.mkdir(parents=True)
    (at / "SOURCES.md").write_text("# sources\n")
    return at


def test_the_nearest_ancestor_with_a_corpus_is_found(tmp_path: Path) -> None:
    repo = tmp_path / "top" / "wt" / "name"
    repo.mkdir(parents=True)
    assert find_corpus(repo, None) is None
    far = _corpus(tmp_path / "shared" / "real-recordings")
    assert find_corpus(repo, None) == far  # a worktree two levels below finds it
    near = _corpus(tmp_path / "top" / "wt" / "shared" / "real-recordings")
    assert find_corpus(repo, None) == near
    assert find_corpus(repo, "") == near  # an empty variable counts as unset


def test_the_variable_wins_and_a_folder_without_sources_md_does_not_count(
    tmp_path: Path,
) -> None:
    repo = tmp_path / "repo"
    repo.mkdir()
    beside = _corpus(tmp_path / "shared" / "real-recordings")
    mine = _corpus(tmp_path / "elsewhere")
    assert find_corpus(repo, str(mine)) == mine
    (tmp_path / "empty").mkdir()
    assert find_corpus(repo, str(tmp_path / "empty")) == beside
    (beside / "SOURCES.md").unlink()
    assert find_corpus(repo, None) is None
    assert find_corpus(repo, str(tmp_path / "empty")) is None
