"""The pipeline runner: a declarative TOML pipeline of stages, with caching.

A pipeline file lists stages in order::

    [pipeline]
    name = "forward-docking"
    workdir = "runs/forward"      # relative to this file; default: beside it
    repo = "local/forward"        # hub repo that dataset outputs are committed to
    # hub = "/path/to/hub"        # default: DOCKRL_HUB or the user cache
    executor = "local"            # or "ray" (address = "ray://host:10001")
    workers = 2

    [[stage]]
    name = "demos"
    kind = "teleop-sim"
    env = "dock-forward"
    episodes = 9

    [[stage]]
    name = "dataset"
    kind = "ingest"
    input = "demos"               # a stage name, a path, or a hub ref; default: previous stage

Every stage writes into ``workdir/<name>``; a dataset stage's output is
committed to ``repo`` on the branch named after the stage (``repo@<name>``),
with its inputs' revision ids (content hashes for inputs outside the hub) as
the revision's ``inputs`` — so ``dockrl hub show`` follows the lineage back
stage by stage. Its *cache key* is the hash of
its kind, its parameters, the fingerprints of its inputs (a hub revision for
datasets, a content hash of files otherwise) and the dockrl version. A stage
whose key is unchanged and whose output is intact is skipped; ``force``
re-runs it (and, through the changed fingerprint, whatever depends on it
when its output changes). The run state is saved after each stage, so an
interrupted run resumes at the first stage that had not finished. Outputs
are written to a temporary directory and renamed into place, so a stage's
directory is complete or absent.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockrl import __version__
from dockrl.errors import ConfigError, DockrlError, OutputExistsError, PipelineError
from dockrl.io.jsonio import read_json_or_none, write_json
from dockrl.io.outputs import refuse_overlap
from dockrl.io.table import check_keys
from dockrl.io.temporaries import move_into_place
from dockrl.io.tomlio import read_toml_file
from dockrl.progress import Progress, prefixed, say

STATE_FILE = ".dockrl-run.json"


@dataclass(frozen=True)
class StageContext:
    """What a stage function gets besides its parameters."""

    name: str
    workdir: Path
    executor_name: str = "local"
    workers: int = 1
    address: str | None = None
    hub_root: Path | None = None
    repo: str | None = None
    seed: int = 0
    progress: Progress | None = None

    @property
    def stage_progress(self) -> Progress | None:
        """``progress`` with the events of the stage function labelled with this stage's name."""
        return prefixed(self.progress, self.name)

    def say(self, message: str) -> None:
        """A message-only progress event from this stage."""
        say(self.progress, self.name, message)


@dataclass(frozen=True)
class StageKind:
    """A kind of stage: ``fn(ctx, inputs, params, out) -> summary dict``.

    ``fn`` must create ``out`` (a directory that does not exist yet).
    ``dataset`` kinds produce a LeRobot dataset, committed to the hub when
    the pipeline names a repo.
    """

    fn: Callable[[StageContext, list[Path], dict[str, Any], Path], dict[str, Any]]
    dataset: bool = False
    help: str = ""


#: kind name -> StageKind. dockrl.pipeline.run.kinds registers the built-ins.
STAGE_KINDS: dict[str, StageKind] = {}


def register_stage(name: str, kind: StageKind) -> None:
    STAGE_KINDS[name] = kind


@dataclass(frozen=True)
class StageSpec:
    name: str
    kind: str
    input: list[str]
    params: dict[str, Any]


@dataclass(frozen=True)
class PipelineSpec:
    name: str
    path: Path
    workdir: Path
    stages: list[StageSpec]
    repo: str | None = None
    hub: Path | None = None
    executor: str = "local"
    workers: int = 1
    address: str | None = None
    seed: int = 0


_PIPELINE_KEYS = {"name", "workdir", "repo", "hub", "executor", "workers", "address", "seed"}


def load_pipeline(path: Path | str) -> PipelineSpec:
    """Parse and validate a pipeline TOML file; errors name the file and key."""
    path = Path(path)
    raw = read_toml_file(path, "pipeline", ConfigError)
    return parse_pipeline(raw, path)


def parse_pipeline(raw: Mapping[str, Any], path: Path) -> PipelineSpec:
    head = raw.get("pipeline", {})
    if not isinstance(head, dict):
        msg = f"{path}: [pipeline] must be a table"
        raise ConfigError(msg)
    check_keys(head, _PIPELINE_KEYS, str(path), "pipeline", ConfigError)
    stages_raw = raw.get("stage")
    if not isinstance(stages_raw, list) or not stages_raw:
        msg = f"{path}: needs at least one [[stage]] table"
        raise ConfigError(msg)
    stages: list[StageSpec] = []
    seen: set[str] = set()
    for i, st in enumerate(stages_raw):
        where = f"{path}: stage[{i}]"
        if not isinstance(st, dict):
            msg = f"{where}: must be a table"
            raise ConfigError(msg)
        params = dict(st)
        kind = params.pop("kind", None)
        if kind not in STAGE_KINDS:
            known = ", ".join(sorted(STAGE_KINDS))
            msg = f"{where}: kind: unknown stage kind {kind!r} (known: {known})"
            raise ConfigError(msg)
        name = str(params.pop("name", kind))
        if name in seen:
            msg = f"{where}: name: duplicate stage name {name!r}"
            raise ConfigError(msg)
        inp = params.pop("input", [stages[-1].name] if stages else [])
        inputs = [inp] if isinstance(inp, str) else list(inp)
        if not all(isinstance(x, str) for x in inputs):
            msg = f"{where}: input: must be a string or a list of strings"
            raise ConfigError(msg)
        seen.add(name)
        stages.append(StageSpec(name=name, kind=str(kind), input=inputs, params=params))
    base = path.resolve().parent  # absolute: stages may change directory or nest paths
    workdir = Path(head.get("workdir", f"{head.get('name', path.stem)}-run"))
    hub = head.get("hub")
    workers = head.get("workers", 1)
    if not isinstance(workers, int) or workers < 1:
        msg = f"{path}: [pipeline]: workers: must be an integer >= 1, got {workers!r}"
        raise ConfigError(msg)
    return PipelineSpec(
        name=str(head.get("name", path.stem)),
        path=path,
        workdir=workdir if workdir.is_absolute() else base / workdir,
        stages=stages,
        repo=head.get("repo"),
        hub=(Path(hub) if Path(hub).is_absolute() else base / hub) if hub else None,
        executor=str(head.get("executor", "local")),
        workers=workers,
        address=head.get("address"),
        seed=int(head.get("seed", 0)),
    )


def tree_hash(path: Path) -> str:
    """Content hash of a file or a directory tree (relative paths + bytes).

    Hidden entries (names starting with '.') are ignored.
    """
    h = hashlib.sha256()
    if path.is_file():
        _hash_file(h, path)
        return h.hexdigest()
    if not path.is_dir():
        msg = f"{path}: no such file or directory"
        raise PipelineError(msg)
    for p in sorted(path.rglob("*")):
        rel = p.relative_to(path)
        if any(part.startswith(".") for part in rel.parts) or not p.is_file():
            continue
        h.update(rel.as_posix().encode() + b"\0")
        _hash_file(h, p)
    return h.hexdigest()


def _hash_file(h: Any, p: Path) -> None:
    with p.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    h.update(b"\0")


def cache_key(kind: str, params: Mapping[str, Any], fingerprints: Iterable[str]) -> str:
    """Hash of what determines a stage's output.

    >>> cache_key("train", {"a": 1}, ["x"]) == cache_key("train", {"a": 1}, ["x"])
    True
    >>> cache_key("train", {"a": 1}, ["x"]) == cache_key("train", {"a": 2}, ["x"])
    False
    """
    blob = json.dumps(
        {"kind": kind, "params": params, "inputs": list(fingerprints), "dockrl": __version__},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


@dataclass
class StageOutcome:
    name: str
    kind: str
    status: str  # "ran" | "cached" | "planned" | "failed"
    key: str
    output: Path
    seconds: float = 0.0
    revision: str | None = None
    summary: dict[str, Any] = field(default_factory=dict)


class Runner:
    """Runs a :class:`PipelineSpec`, skipping stages whose cache key is unchanged."""

    def __init__(
        self,
        spec: PipelineSpec,
        *,
        force: Iterable[str] = (),
        on_event: Callable[[str, StageOutcome], None] | None = None,
        progress: Progress | None = None,
    ) -> None:
        self.spec = spec
        self.force = set(force)
        names = {s.name for s in spec.stages}
        bad = self.force - names - {"all"}
        if bad:
            msg = f"force: no stage named {', '.join(sorted(bad))} in {spec.path}"
            raise ConfigError(msg)
        self.on_event = on_event or (lambda _e, _o: None)
        self.progress = progress
        self.state_path = spec.workdir / STATE_FILE

    def _load_state(self) -> dict[str, Any]:
        data = read_json_or_none(self.state_path)  # absent or damaged: only costs re-running
        return data if isinstance(data, dict) and "stages" in data else {"stages": {}}

    def _save_state(self, state: dict[str, Any]) -> None:
        self.spec.workdir.mkdir(parents=True, exist_ok=True)
        write_json(self.state_path, state, sort_keys=True)

    def _resolve_input(self, ref: str, done: dict[str, StageOutcome]) -> tuple[Path, str]:
        """An input's directory and fingerprint: a stage's output (its revision id when
        committed), a path (content hash) or a hub ref (``resolve_dataset``; its id)."""
        if ref in done:
            out = done[ref]
            return out.output, out.revision or _fingerprint(out)
        path = Path(ref)
        if not path.is_absolute():
            path = self.spec.path.resolve().parent / path
        if path.exists():
            return path, tree_hash(path)
        from dockrl.datasets.hub.store import Hub, resolve_dataset

        hub = Hub(self.spec.hub)
        try:
            local = resolve_dataset(ref, hub)
        except DockrlError as err:
            msg = f"{self.spec.path}: input {ref!r}: not a stage, a path or a hub ref ({err})"
            raise ConfigError(msg) from err
        return local, str(hub.resolve(ref).id)

    def run(self, *, dry_run: bool = False) -> list[StageOutcome]:
        state = self._load_state()
        done: dict[str, StageOutcome] = {}
        outcomes: list[StageOutcome] = []
        dirty = False  # once a stage is planned to run, dry-run cannot hash its output
        for st in self.spec.stages:
            kind = STAGE_KINDS[st.kind]
            out_dir = self.spec.workdir / st.name
            if dirty and dry_run:
                o = StageOutcome(st.name, st.kind, "planned", "?", out_dir)
                outcomes.append(o)
                done[st.name] = o
                continue
            inputs, prints = [], []
            for ref in st.input:
                p, fp = self._resolve_input(ref, done)
                inputs.append(p)
                prints.append(fp)
            lineage = dict(zip(st.input, prints, strict=True))
            key = cache_key(st.kind, st.params, prints)
            prev = state["stages"].get(st.name, {})
            forced = st.name in self.force or "all" in self.force
            cached = (
                not forced
                and prev.get("key") == key
                and out_dir.exists()
                and prev.get("fingerprint") == _dir_fingerprint(out_dir)
            )
            if cached:
                o = StageOutcome(
                    st.name,
                    st.kind,
                    "cached",
                    key,
                    out_dir,
                    revision=prev.get("revision"),
                    summary=prev.get("summary", {}),
                )
            elif dry_run:
                o = StageOutcome(st.name, st.kind, "planned", key, out_dir)
                dirty = True
            else:
                o = self._run_stage(st, kind, inputs, key, out_dir, lineage)
                state["stages"][st.name] = {
                    "key": key,
                    "kind": st.kind,
                    "fingerprint": _dir_fingerprint(out_dir),
                    "revision": o.revision,
                    "summary": o.summary,
                    "seconds": round(o.seconds, 3),
                    "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                }
                self._save_state(state)
            self.on_event("stage", o)
            outcomes.append(o)
            done[st.name] = o
        return outcomes

    def _run_stage(
        self,
        st: StageSpec,
        kind: StageKind,
        inputs: list[Path],
        key: str,
        out_dir: Path,
        lineage: dict[str, str],
    ) -> StageOutcome:
        try:  # replacing the stage's directory never takes an input or the hub with it
            from dockrl.datasets.hub.model import default_root

            refuse_overlap(out_dir, [*inputs, self.spec.hub or default_root()])
        except OutputExistsError as err:
            msg = f"{self.spec.path}: stage {st.name!r} ({st.kind}): {err}"
            raise PipelineError(msg) from err
        self.on_event("start", StageOutcome(st.name, st.kind, "running", key, out_dir))
        tmp_root = self.spec.workdir / f".tmp-{st.name}"
        shutil.rmtree(tmp_root, ignore_errors=True)
        tmp_root.mkdir(parents=True)
        tmp_out = tmp_root / "out"
        ctx = StageContext(
            name=st.name,
            workdir=self.spec.workdir,
            executor_name=self.spec.executor,
            workers=self.spec.workers,
            address=self.spec.address,
            hub_root=self.spec.hub,
            repo=self.spec.repo,
            seed=self.spec.seed,
            progress=self.progress,
        )
        t0 = time.perf_counter()
        try:
            summary = kind.fn(ctx, inputs, dict(st.params), tmp_out)
        except DockrlError as err:
            shutil.rmtree(tmp_root, ignore_errors=True)
            detail = str(err).removeprefix(f"stage {st.name!r}: ")  # stages.py names it too
            msg = f"{self.spec.path}: stage {st.name!r} ({st.kind}): {detail}"
            raise PipelineError(msg) from err
        except BaseException:
            shutil.rmtree(tmp_root, ignore_errors=True)
            raise
        if not tmp_out.exists():
            shutil.rmtree(tmp_root, ignore_errors=True)
            msg = f"stage {st.name!r} ({st.kind}) produced no output"
            raise PipelineError(msg)
        move_into_place(tmp_out, out_dir)  # the old output removed once the new is in place
        shutil.rmtree(tmp_root, ignore_errors=True)
        seconds = time.perf_counter() - t0
        revision = None
        if kind.dataset and self.spec.repo:
            revision = self._commit(st, out_dir, lineage)
        return StageOutcome(
            st.name, st.kind, "ran", key, out_dir, seconds, revision, dict(summary or {})
        )

    def _commit(self, st: StageSpec, out_dir: Path, lineage: dict[str, str]) -> str:
        """Commit a dataset stage's output on the branch named after the stage
        (``repo@<stage>``), its inputs' revision ids (or content hashes) as lineage."""
        from dockrl.datasets.hub.store import Hub

        hub = Hub(self.spec.hub)
        rev = hub.commit(
            str(self.spec.repo),
            out_dir,
            message=f"{self.spec.name}: stage {st.name} ({st.kind})",
            branch=st.name,
            stage=st.kind,
            params=st.params,
            inputs=lineage,
        )
        return str(rev.id)


def _dir_fingerprint(path: Path) -> str:
    """Cheap integrity fingerprint of an output: file names, sizes, mtimes."""
    h = hashlib.sha256()
    for p in sorted(path.rglob("*")):
        if p.is_file():
            st = p.stat()
            h.update(f"{p.relative_to(path).as_posix()}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()


def _fingerprint(o: StageOutcome) -> str:
    return o.revision or tree_hash(o.output)
