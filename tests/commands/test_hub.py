"""``dockrl hub …`` through the real CLI entry (click CliRunner)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner, Result

from dockrl.cli import app
from dockrl.datasets.hub.store import Hub
from dockrl.errors import HubCorruptError, HubError, OutputExistsError, RevisionNotFoundError
from tests.datasets.hub.support import GRID_SPEC, make_dataset
from tests.datasets.hub.test_remote import FakeHfApi


def _run(hub: Path, *args: str, ok: bool = True) -> Result:
    result = CliRunner().invoke(app, ["hub", "--hub", str(hub), *args])
    if ok:
        assert result.exit_code == 0, (result.output, result.exception)
    return result


def _fails(hub: Path, *args: str) -> BaseException:
    result = _run(hub, *args, ok=False)
    assert result.exit_code == 1
    assert result.exception is not None
    return result.exception


def test_commit_log_show_tag_checkout(tmp_path: Path) -> None:
    hub = tmp_path / "hub"
    src = make_dataset(tmp_path / "ds")
    out = _run(
        hub,
        "commit",
        str(src),
        "--repo",
        "lab/dock",
        "-m",
        "first demos",
        "--stage",
        "ingest",
        "--param",
        "fps=10",
        "--param",
        "name=x",
        "--tag",
        "v1",
    ).output
    rev_id = out.strip().splitlines()[-1]
    rev = Hub(hub).resolve("lab/dock@v1")
    assert rev.id == rev_id and rev.params == {"fps": 10, "name": "x"} and rev.stage == "ingest"
    assert f"committed lab/dock@{rev.short} on main" in out
    again = _run(
        hub,
        "commit",
        str(src),
        "--repo",
        "lab/dock",
        "-m",
        "x",
        "--stage",
        "ingest",
        "--param",
        "fps=10",
        "--param",
        "name=x",
    ).output
    assert f"unchanged, head is lab/dock@{rev.short}" in again
    (src / "meta" / "stats.json").write_text("{}")
    second = _run(hub, "commit", str(src), "--repo", "lab/dock", "-m", "stats gone").output.split()[
        -1
    ]

    log = _run(hub, "log", "lab/dock").output.splitlines()
    assert log[0].startswith(f"{second[:12]} (main)") and log[0].endswith("stats gone")
    assert log[1].startswith(f"{rev.short} (tag:v1)") and "[ingest] first demos" in log[1]
    records = [
        json.loads(line)
        for line in _run(hub, "log", "lab/dock", "--json", "-n", "1").output.splitlines()
    ]
    assert [r["id"] for r in records] == [second] and records[0]["parents"] == [rev.id]

    shown = _run(hub, "show", f"lab/dock@{rev.id[:8]}", "--files").output
    assert f"revision {rev.id} (tag:v1)" in shown and 'params   {"fps": 10, "name": "x"}' in shown
    assert f"{rev.files['meta/info.json'].sha256[:12]}" in shown
    as_json = json.loads(_run(hub, "show", "lab/dock", "--json").output)
    assert as_json["id"] == second and as_json["message"] == "stats gone"

    assert "tagged lab/dock@" in _run(hub, "tag", "lab/dock", "v2").output
    assert Hub(hub).tags("lab/dock") == {"v1": rev.id, "v2": second}
    assert "branch exp" in _run(hub, "branch", "lab/dock@v1", "exp").output

    co = tmp_path / "co"
    assert str(co) in _run(hub, "checkout", "lab/dock@v1", str(co)).output
    assert json.loads((co / "meta" / "stats.json").read_text())["observation.state"]["count"] == [7]
    assert (
        json.loads((co / "meta" / "dockrl.json").read_text())["lineage"]["message"] == "first demos"
    )


def test_diff_prints_episodes_stats_and_coverage(tmp_path: Path) -> None:
    hub = tmp_path / "hub"
    a = make_dataset(tmp_path / "a", (2,), states=[0, 1], discretizer=GRID_SPEC)
    b = make_dataset(
        tmp_path / "b", (2, 3), offset=1.0, states=[0, 1, 2, 3, 4], discretizer=GRID_SPEC
    )
    _run(hub, "commit", str(a), "--repo", "lab/g", "-m", "a", "--tag", "a")
    _run(hub, "commit", str(b), "--repo", "lab/g", "-m", "b")
    out = _run(hub, "diff", "lab/g@a", "lab/g").output
    assert "episodes 1 -> 2   frames 2 -> 5" in out
    assert "episodes added: 1" in out and "episodes changed: 0" in out
    assert "M data/chunk-000/file-000.parquet" in out
    assert (
        "coverage a: 2 states of 25 = 8.00%" in out and "coverage b: 5 states of 25 = 20.00%" in out
    )
    assert "coverage delta: +12.00%" in out and "new states in b: 3" in out
    assert "stats observation.state: mean [+1.3, +2.6]  max [+2, +4]  count [+3]" in out
    data = json.loads(_run(hub, "diff", "lab/g@a", str(b), "--json").output)
    assert data["episodes_added"] == [1] and data["coverage_b"]["fraction"] == pytest.approx(0.2)
    assert data["coverage_delta"] == pytest.approx(0.12)


def test_verify_and_gc(tmp_path: Path) -> None:
    hub_dir = tmp_path / "hub"
    _run(hub_dir, "commit", str(make_dataset(tmp_path / "a")), "--repo", "lab/d", "-m", "a")
    hub = Hub(hub_dir)
    first = hub.resolve("lab/d")
    hub.commit("lab/d", make_dataset(tmp_path / "b", offset=3), message="b")
    hub.commit(
        "lab/d", make_dataset(tmp_path / "c", offset=4), message="c", parents=[first.id], force=True
    )
    assert "ok: 3 revisions" in _run(hub_dir, "verify").output
    out = _run(hub_dir, "gc").output
    assert "revisions" in out and "removed 0 objects" not in out
    freed = int(out.rsplit("(", 1)[1].split()[0])
    assert freed > 0
    assert "removed 0 objects, 0 revisions" in _run(hub_dir, "gc").output
    entry = first.files["meta/info.json"]
    obj = hub.objects.path(entry.sha256)
    obj.chmod(0o644)
    obj.write_text("{}")
    err = _fails(hub_dir, "verify", "lab/d")
    assert isinstance(err, HubCorruptError) and "2 problem(s); first: lab/d@" in str(
        err
    )  # a and c share info.json
    assert "meta/info.json" in str(err)


def test_errors_are_one_line_hub_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    hub = tmp_path / "hub"
    (tmp_path / "plain").mkdir()
    err = _fails(hub, "commit", str(tmp_path / "plain"), "--repo", "lab/d", "-m", "x")
    assert isinstance(err, HubError) and "meta/info.json: missing" in str(err)
    err = _fails(
        hub,
        "commit",
        str(make_dataset(tmp_path / "a")),
        "--repo",
        "lab/d",
        "-m",
        "x",
        "--param",
        "nokey",
    )
    assert isinstance(err, HubError) and str(err) == "--param 'nokey': expected KEY=VALUE"
    err = _fails(hub, "show", "lab/none")
    assert isinstance(err, RevisionNotFoundError) and "lab/none: repo: no repo" in str(err)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    _run(hub, "commit", str(tmp_path / "a"), "--repo", "lab/d", "-m", "x")
    err = _fails(hub, "push", "lab/d")
    assert "HF_HUB_OFFLINE is set" in str(err) and "\n" not in str(err)


def test_env_var_picks_the_hub(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DOCKRL_HUB", str(tmp_path / "envhub"))
    result = CliRunner().invoke(
        app, ["hub", "commit", str(make_dataset(tmp_path / "a")), "--repo", "lab/e", "-m", "m"]
    )
    assert result.exit_code == 0, result.output
    assert Hub(tmp_path / "envhub").branches("lab/e")


def test_push_and_pull_through_the_cli(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import huggingface_hub

    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    served = make_dataset(tmp_path / "served", (1, 1))
    api = FakeHfApi(served=served)

    def factory(*args: Any, **kwargs: Any) -> FakeHfApi:
        return api

    monkeypatch.setattr(huggingface_hub, "HfApi", factory)
    hub = tmp_path / "hub"
    out = _run(hub, "pull", "lab/p@v3.0", "--repo-id", "me/p").output
    rev = Hub(hub).resolve("lab/p")
    assert f"pulled into lab/p@{rev.short}" in out and rev.stage == "pull"
    out = _run(hub, "push", "lab/p", "--repo-id", "me/p2").output
    assert f"https://huggingface.co/datasets/me/p2/tree/{rev.id}" in out
    assert [c[0] for c in api.calls][1:3] == ["create_repo", "upload_folder"]


def test_ls_lists_repos_branches_and_tags(tmp_path: Path) -> None:
    hub = tmp_path / "hub"
    _run(
        hub,
        "commit",
        str(make_dataset(tmp_path / "a")),
        "--repo",
        "lab/a",
        "-m",
        "a",
        "--tag",
        "t1",
    )
    _run(hub, "commit", str(make_dataset(tmp_path / "b")), "--repo", "lab/b", "-m", "b")
    heads = {r: Hub(hub).branches(r)["main"][:12] for r in ("lab/a", "lab/b")}
    assert _run(hub, "ls").output.splitlines() == [
        f"lab/a  main@{heads['lab/a']}",
        f"lab/b  main@{heads['lab/b']}",
    ]
    lines = [line.split() for line in _run(hub, "ls", "lab/a").output.splitlines()]
    assert lines == [["branch", "main", heads["lab/a"]], ["tag", "t1", heads["lab/a"]]]
    assert isinstance(_fails(hub, "ls", "lab/zz"), RevisionNotFoundError)


def test_bad_param_fails_before_hashing(tmp_path: Path) -> None:
    hub = tmp_path / "hub"
    src = str(make_dataset(tmp_path / "a"))
    bad = _run(hub, "commit", src, "--repo", "lab/d", "-m", "x", "--param", "nokey", ok=False)
    assert bad.exit_code == 1 and "hub files" not in bad.output
    assert not (hub / "repos" / "lab" / "d").exists()
    good = _run(hub, "commit", src, "--repo", "lab/d", "-m", "x", "--param", "k=1")
    assert "hub files" in good.output


def test_checkout_refuses_a_non_empty_destination_unless_overwrite(tmp_path: Path) -> None:
    hub = tmp_path / "hub"
    Hub(hub).commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    dest = tmp_path / "co"
    dest.mkdir()
    (dest / "mine.txt").write_text("keep")
    err = _fails(hub, "checkout", "lab/dock", str(dest))
    assert isinstance(err, OutputExistsError) and str(err).startswith(f"{dest}: already exists")
    assert [p.name for p in dest.iterdir()] == ["mine.txt"]
    out = _run(hub, "checkout", "lab/dock", str(dest), "--overwrite").output
    assert f"to {dest}" in out
    assert not (dest / "mine.txt").exists() and (dest / "meta" / "info.json").is_file()
