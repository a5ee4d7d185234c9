"""Push / pull through huggingface_hub, checked offline with a fake HfApi."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest

from dockrl.datasets.hub.remote import DATASET_PATTERNS, offline, pull, push
from dockrl.datasets.hub.store import Hub
from dockrl.errors import HubError
from tests.datasets.hub.support import make_dataset


class FakeHfApi:
    """Records calls; ``snapshot_download`` copies ``served`` into ``local_dir``."""

    def __init__(self, served: Path | None = None, fail: BaseException | None = None) -> None:
        self.calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = []
        self.served = served
        self.fail = fail
        self.uploaded: dict[str, bytes] = {}

    def _record(self, name: str, *args: Any, **kwargs: Any) -> None:
        self.calls.append((name, args, kwargs))
        if self.fail is not None:
            raise self.fail

    def create_repo(self, repo_id: str, **kwargs: Any) -> str:
        self._record("create_repo", repo_id, **kwargs)
        return f"https://huggingface.co/datasets/{repo_id}"

    def upload_folder(self, **kwargs: Any) -> Any:
        self._record("upload_folder", **kwargs)
        root = Path(kwargs["folder_path"])
        self.uploaded = {
            p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()
        }
        return type("CommitInfo", (), {"oid": "c0ffee" * 6 + "abcd"})()

    def create_tag(self, repo_id: str, **kwargs: Any) -> None:
        self._record("create_tag", repo_id, **kwargs)

    def delete_tag(self, repo_id: str, **kwargs: Any) -> None:
        self._record("delete_tag", repo_id, **kwargs)
        from huggingface_hub.errors import RevisionNotFoundError

        err = RevisionNotFoundError.__new__(RevisionNotFoundError)  # no HTTP response needed
        Exception.__init__(err, "no such tag")
        raise err

    def snapshot_download(self, repo_id: str, **kwargs: Any) -> str:
        self._record("snapshot_download", repo_id, **kwargs)
        assert self.served is not None
        dest = Path(kwargs["local_dir"])
        shutil.copytree(self.served, dest)
        (dest / ".cache" / "huggingface").mkdir(parents=True)
        (dest / ".cache" / "huggingface" / "x.lock").write_text("")
        (dest / ".gitattributes").write_text("*.parquet filter=lfs\n")
        return str(dest)


@pytest.fixture(autouse=True)
def _online(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)


def test_push_uploads_the_checkout_and_tags_the_revision(tmp_path: Path) -> None:
    hub = Hub(tmp_path / "hub")
    rev = hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="demos")
    api = FakeHfApi()
    result = push(hub, "lab/dock", repo_id="me/dock", api=api)
    names = [c[0] for c in api.calls]
    assert names == ["create_repo", "upload_folder", "create_tag", "delete_tag", "create_tag"]
    assert api.calls[0][1] == ("me/dock",) and api.calls[0][2]["repo_type"] == "dataset"
    upload = api.calls[1][2]
    assert upload["repo_id"] == "me/dock" and upload["repo_type"] == "dataset"
    assert upload["delete_patterns"] == DATASET_PATTERNS
    assert Path(upload["folder_path"]) == hub.materialize(rev.spec)
    assert set(api.uploaded) == set(rev.files)
    tag = api.calls[2][2]
    assert tag["tag"] == rev.id and tag["revision"] == "c0ffee" * 6 + "abcd"
    assert api.calls[4][2]["tag"] == "v3.0"  # what LeRobotDataset resolves
    assert result.tags == (rev.id, "v3.0") and result.url.endswith(f"me/dock/tree/{rev.id}")


def test_pull_commits_the_download_without_hf_files(tmp_path: Path) -> None:
    served = make_dataset(tmp_path / "served", (2, 2))
    hub = Hub(tmp_path / "hub")
    api = FakeHfApi(served=served)
    rev = pull(hub, "lab/dock@v3.0", repo_id="me/dock", api=api)
    call = api.calls[0]
    assert call[1] == ("me/dock",) and call[2]["revision"] == "v3.0"
    assert call[2]["repo_type"] == "dataset"
    assert set(rev.files) == {
        "data/chunk-000/file-000.parquet",
        "meta/info.json",
        "meta/stats.json",
        "meta/dockrl.json",
    }
    assert rev.stage == "pull" and rev.params == {
        "remote": "hf",
        "repo_id": "me/dock",
        "revision": "v3.0",
    }
    out = hub.checkout(rev.spec, tmp_path / "co")
    assert (out / "data/chunk-000/file-000.parquet").read_bytes() == (
        served / "data/chunk-000/file-000.parquet"
    ).read_bytes()
    assert hub.branches("lab/dock") == {"main": rev.id}


def test_hf_hub_offline_gives_one_line_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    hub = Hub(tmp_path / "hub")
    hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    assert offline()
    api = FakeHfApi()
    with pytest.raises(HubError, match=r"^hf:me/dock: HF_HUB_OFFLINE is set: no network access"):
        push(hub, "lab/dock", repo_id="me/dock", api=api)
    with pytest.raises(HubError, match=r"^hf:lab/dock@v1: HF_HUB_OFFLINE is set"):
        pull(hub, "lab/dock@v1")
    assert api.calls == []


def test_remote_failures_become_one_line_hub_errors(tmp_path: Path) -> None:
    from huggingface_hub.errors import OfflineModeIsEnabled

    hub = Hub(tmp_path / "hub")
    before = hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    failing = FakeHfApi(fail=OfflineModeIsEnabled("Cannot reach https://huggingface.co\nmore"))
    with pytest.raises(
        HubError, match=r"^hf:lab/dock: OfflineModeIsEnabled: Cannot reach https://huggingface.co$"
    ):
        push(hub, "lab/dock", api=failing)
    with pytest.raises(HubError, match=r"^hf:lab/dock@main: ConnectionError: down$"):
        pull(
            hub, "lab/dock", download=lambda *a, **k: (_ for _ in ()).throw(ConnectionError("down"))
        )
    assert hub.branches("lab/dock") == {"main": before.id}


def test_pull_of_a_non_dataset_is_rejected(tmp_path: Path) -> None:
    served = tmp_path / "served"
    served.mkdir()
    (served / "README.md").write_text("hi")
    hub = Hub(tmp_path / "hub")
    with pytest.raises(HubError, match=r"meta/info.json: missing, not a LeRobot dataset"):
        pull(hub, "lab/dock", api=FakeHfApi(served=served))
    assert hub.repos() == []
