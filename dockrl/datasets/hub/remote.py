"""Push hub revisions to, and pull them from, the Hugging Face Hub.

``push`` uploads the revision's checkout as a dataset repo (``HfApi.
upload_folder``), tags the upload with the revision id and moves the
codebase-version tag (``v3.0``, what ``LeRobotDataset`` resolves) to it.
``pull`` downloads a snapshot (``snapshot_download(revision=...)``) and
commits it locally with stage ``pull``. The ``HfApi`` object is injectable
so the calls can be checked offline; ``HF_HUB_OFFLINE`` gives a one-line
:class:`~dockrl.errors.HubError` before any network call.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dockrl.datasets.hub.store import Hub, Revision, parse_ref
from dockrl.datasets.lerobot.info import INFO_PATH
from dockrl.errors import HubError
from dockrl.io.jsonio import read_json_or_none

REPO_TYPE = "dataset"
#: Remote paths a push replaces (files of older revisions there are deleted).
DATASET_PATTERNS = ["data/*", "meta/*", "videos/*", "images/*"]
#: Downloaded paths that are not part of the dataset.
PULL_EXCLUDE = [".cache/*", ".gitattributes"]
_TRUE = {"1", "on", "yes", "true"}


#: ``huggingface_hub.HfApi`` or a stand-in with its ``create_repo``,
#: ``upload_folder``, ``create_tag``, ``delete_tag`` and ``snapshot_download``.
HfApiLike = Any


@dataclass(frozen=True)
class PushResult:
    """Where a push went."""

    repo_id: str
    revision: str
    commit: str | None
    tags: tuple[str, ...]

    @property
    def url(self) -> str:
        """The dataset page of the pushed revision."""
        return f"https://huggingface.co/datasets/{self.repo_id}/tree/{self.revision}"


def offline() -> bool:
    """True when ``HF_HUB_OFFLINE`` is set (in the environment or huggingface_hub)."""
    if os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in _TRUE:
        return True
    from huggingface_hub import constants

    return bool(getattr(constants, "HF_HUB_OFFLINE", False))


def _remote_errors() -> tuple[type[BaseException], ...]:
    from huggingface_hub import errors

    found: list[type[BaseException]] = [OSError, ValueError]
    for name in (
        "HfHubHTTPError",
        "OfflineModeIsEnabled",
        "LocalEntryNotFoundError",
        "HFValidationError",
        "EntryNotFoundError",
    ):
        cls = getattr(errors, name, None)
        if isinstance(cls, type) and issubclass(cls, BaseException):
            found.append(cls)
    for http in ("httpx", "httpx2"):  # the HTTP client huggingface_hub uses
        with contextlib.suppress(ImportError):
            cls = getattr(importlib.import_module(http), "HTTPError", None)
            if isinstance(cls, type) and issubclass(cls, BaseException):
                found.append(cls)
    return tuple(found)


@contextlib.contextmanager
def _remote(what: str) -> Iterator[None]:
    """Turn any huggingface_hub / network failure into one HubError line."""
    try:
        yield
    except HubError:
        raise
    except _remote_errors() as err:
        first = (str(err).strip().splitlines() or [""])[0]
        msg = f"{what}: {type(err).__name__}: {first}"
        raise HubError(msg) from err


def _check_online(what: str) -> None:
    if offline():
        msg = f"{what}: HF_HUB_OFFLINE is set: no network access (unset it to push or pull)"
        raise HubError(msg)


def _api(api: HfApiLike | None) -> HfApiLike:
    if api is not None:
        return api
    from huggingface_hub import HfApi

    return HfApi()


def _codebase_version(root: Path) -> str | None:
    info = read_json_or_none(root / INFO_PATH)
    version = info.get("codebase_version") if isinstance(info, dict) else None
    return version if isinstance(version, str) else None


def push(
    hub: Hub,
    ref: str,
    *,
    repo_id: str | None = None,
    private: bool | None = None,
    api: HfApiLike | None = None,
) -> PushResult:
    """Upload the revision ``ref`` to the HF dataset repo ``repo_id`` (default: its repo)."""
    rev = hub.resolve(ref)
    target = repo_id or rev.repo
    what = f"hf:{target}"
    _check_online(what)
    folder = hub.materialize(rev.spec)
    client = _api(api)
    tags = [rev.id]
    with _remote(what):
        client.create_repo(target, repo_type=REPO_TYPE, exist_ok=True, private=private)
        info = client.upload_folder(
            repo_id=target,
            folder_path=str(folder),
            repo_type=REPO_TYPE,
            commit_message=f"dockrl {rev.repo}@{rev.short}: {rev.message}"[:200],
            delete_patterns=DATASET_PATTERNS,
        )
        commit = getattr(info, "oid", None)
        client.create_tag(
            target,
            tag=rev.id,
            tag_message=rev.message,
            revision=commit,
            repo_type=REPO_TYPE,
            exist_ok=True,
        )
        version = _codebase_version(folder)
        if version is not None:
            from huggingface_hub.errors import RevisionNotFoundError as HfRevisionNotFound

            with contextlib.suppress(HfRevisionNotFound):
                client.delete_tag(target, tag=version, repo_type=REPO_TYPE)
            client.create_tag(target, tag=version, revision=commit, repo_type=REPO_TYPE)
            tags.append(version)
    return PushResult(target, rev.id, commit, tuple(tags))


def pull(
    hub: Hub,
    spec: str,
    *,
    repo_id: str | None = None,
    branch: str = "main",
    api: HfApiLike | None = None,
    download: Callable[..., Any] | None = None,
) -> Revision:
    """Download ``org/name[@rev]`` from the HF Hub and commit it to the local repo.

    ``repo_id`` is the remote repo (default: the local ``org/name``);
    ``@rev`` a remote branch, tag (e.g. a pushed revision id) or commit.
    ``download`` replaces ``snapshot_download`` (tests).
    """
    repo, revision = parse_ref(spec)
    target = repo_id or repo
    what = f"hf:{target}@{revision or 'main'}"
    _check_online(what)
    fetch = download if download is not None else _api(api).snapshot_download
    tmp = Path(tempfile.mkdtemp(prefix="dockrl-pull-"))
    try:
        with _remote(what):
            path = Path(
                fetch(target, repo_type=REPO_TYPE, revision=revision, local_dir=str(tmp / "snap"))
            )
        return hub.commit(
            repo,
            path,
            message=f"pull {target}@{revision or 'main'} from the Hugging Face Hub",
            branch=branch,
            stage="pull",
            params={"remote": "hf", "repo_id": target, "revision": revision},
            exclude=PULL_EXCLUDE,
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
