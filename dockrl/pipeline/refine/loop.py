"""The incremental refinement loop (paper Section 6, automated).

From a dataset revision, repeat: train → evaluate from random starts →
collect the failed starts → request ``k`` new demonstrations in the most
frequent failure regions (:mod:`dockrl.pipeline.refine.failure_regions`) → ingest
and discretize them → merge and commit a new revision tagged
``iteration-<k>`` → retrain; stop at a target success rate, after a budget
of iterations, or of demonstrations. A *control* arm adds the same number of
demonstrations from uniformly random starts (the DAgger question); both arms
start from the same revision and are evaluated with the same seeds.

The stages are injected (:class:`RefineStages`), so the loop is tested with
fakes and wired to the real simulator, tele-operator, ingest, discretize,
train and hub by :func:`dockrl.pipeline.refine.sim.build_sim_refiner`.
Without a ``collect`` stage (a real robot) the loop writes the requested
starts to ``DIR/requests/iteration-<k>.json`` and pauses; :meth:`Refiner.resume`
takes the operator's recordings and continues. All progress is kept in
``DIR/state.json``.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import PipelineError
from dockrl.evaluation.metrics import step_stats, wilson_interval
from dockrl.evaluation.rollouts import OUTCOMES
from dockrl.pipeline.refine.failure_regions import Workspace, target_starts

FloatArray = NDArray[np.float64]
TARGETED, CONTROL = "targeted", "control"
STATE_FILE = "state.json"


@dataclass(frozen=True)
class EpisodeOutcomes:
    """Per-episode start pose, outcome and step count of one evaluation."""

    starts: FloatArray
    outcomes: tuple[str, ...]
    steps: tuple[int, ...]

    def __post_init__(self) -> None:
        n = len(self.outcomes)
        if self.starts.shape[0] != n or len(self.steps) != n:
            msg = (
                f"evaluation: starts/outcomes/steps: need one per episode, got "
                f"{self.starts.shape[0]}/{n}/{len(self.steps)}"
            )
            raise PipelineError(msg)
        bad = sorted(set(self.outcomes) - set(OUTCOMES))
        if bad:
            msg = f"evaluation: outcome: need one of {OUTCOMES}, got {bad}"
            raise PipelineError(msg)

    def count(self, outcome: str) -> int:
        """Number of episodes that ended with ``outcome``."""
        return sum(o == outcome for o in self.outcomes)

    def failed_starts(self) -> FloatArray:
        """Start poses of the episodes that aborted or ended in a false positive."""
        sel = np.array([o != "success" for o in self.outcomes], dtype=bool)
        return self.starts[sel] if len(sel) else self.starts[:0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (``from_dict`` inverts it)."""
        return {
            "starts": self.starts.tolist(),
            "outcomes": list(self.outcomes),
            "steps": list(self.steps),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeOutcomes:
        """Inverse of :meth:`to_dict`."""
        starts = np.asarray(d["starts"], dtype=np.float64).reshape(len(d["outcomes"]), -1)
        return cls(starts, tuple(d["outcomes"]), tuple(int(s) for s in d["steps"]))


@dataclass(frozen=True)
class DatasetSummary:
    """Size and state coverage (fraction of discrete states visited) of a dataset."""

    episodes: int
    frames: int
    coverage: float


@dataclass
class RefineStages:
    """The injected stages; paths in, paths out.

    - ``train(dataset, out_dir, seed) -> policy_dir``
    - ``evaluate(policy_dir, n_episodes, seed) -> EpisodeOutcomes``
    - ``collect(starts (k, d), out_dir, seed) -> [recording]`` or None for a
      human operator (the loop then writes a request file and pauses)
    - ``ingest(recordings, reference_dataset, out_dir) -> dataset`` (the
      reference gives the topic map)
    - ``discretize(dataset, reference_dataset, out_dir) -> dataset`` (the
      reference gives the discretizer spec)
    - ``merge(base, addition, out_dir) -> dataset``
    - ``summarize(dataset) -> DatasetSummary``
    - ``commit(dataset, arm, tag, parent_revision, lineage) -> revision`` (the
      store decides where each arm's revisions go; ``tag`` is ``iteration-<k>``)
    """

    train: Callable[[Path, Path, int], Path]
    evaluate: Callable[[Path, int, int], EpisodeOutcomes]
    ingest: Callable[[Sequence[Path], Path, Path], Path]
    discretize: Callable[[Path, Path, Path], Path]
    merge: Callable[[Path, Path, Path], Path]
    summarize: Callable[[Path], DatasetSummary]
    commit: Callable[[Path, str, str, str | None, dict[str, Any]], str]
    workspace: Workspace
    collect: Callable[[FloatArray, Path, int], list[Path]] | None = None


@dataclass(frozen=True)
class RefineConfig:
    """Loop parameters (the ``dockrl refine`` options)."""

    iterations: int = 3
    demos_per_iteration: int = 5
    eval_episodes: int = 20
    target_success: float = 0.9
    max_demos: int | None = None
    seed: int = 0
    control: bool = True
    cells: tuple[int, ...] = (4, 4, 3)
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        checks = {
            "iterations": self.iterations >= 0,
            "demos_per_iteration": self.demos_per_iteration >= 1,
            "eval_episodes": self.eval_episodes >= 1,
            "target_success": 0.0 <= self.target_success <= 1.0,
            "max_demos": self.max_demos is None or self.max_demos >= 0,
        }
        for name, ok in checks.items():
            if not ok:
                msg = f"refine: {name}: out of range ({getattr(self, name)!r})"
                raise PipelineError(msg)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        d = asdict(self)
        d["cells"] = list(self.cells)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RefineConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(**{**d, "cells": tuple(d["cells"])})


def derive_seed(*parts: int) -> int:
    """A 31-bit seed derived from integers (stable across runs and platforms).

    >>> derive_seed(0, 1) == derive_seed(0, 1) != derive_seed(0, 2)
    True
    """
    return int(np.random.SeedSequence(list(parts)).generate_state(1)[0] & 0x7FFFFFFF)


def evaluation_row(
    arm: str,
    iteration: int,
    revision: str,
    demos: int,
    summary: DatasetSummary,
    result: EpisodeOutcomes,
    policy: str,
) -> dict[str, Any]:
    """One report row: dataset size and coverage, outcome rates with Wilson 95% intervals.

    >>> r = evaluation_row("targeted", 0, "abc", 0, DatasetSummary(3, 30, 0.1),
    ...     EpisodeOutcomes(np.zeros((2, 1)), ("success", "aborted"), (5, 9)), "p")
    >>> r["success"], r["aborted"], r["success_rate"], r["mean_steps"]
    (1, 1, 0.5, 5.0)
    """
    n = len(result.outcomes)
    row: dict[str, Any] = {
        "arm": arm,
        "iteration": iteration,
        "revision": revision,
        "policy": policy,
        "demos_added": demos,
        "episodes": summary.episodes,
        "frames": summary.frames,
        "coverage": summary.coverage,
        "n_eval": n,
    }
    for outcome in OUTCOMES:
        k = result.count(outcome)
        row[outcome] = k
        row[f"{outcome}_rate"] = k / n
        row[f"{outcome}_ci"] = list(wilson_interval(k, n))
    ok_steps = [s for s, o in zip(result.steps, result.outcomes, strict=True) if o == "success"]
    row["mean_steps"] = step_stats(ok_steps).mean
    return row


@dataclass
class RefineResult:
    """What the loop did: rows per (arm, iteration), why it stopped, where things are."""

    out_dir: Path
    status: str
    stop_reason: str
    rows: list[dict[str, Any]]
    config: RefineConfig
    request_file: Path | None = None

    def path(self, value: str) -> Path:
        """A row's ``policy`` / ``dataset`` entry as a path (relative ones are in ``out_dir``)."""
        p = Path(value)
        return p if p.is_absolute() else self.out_dir / p

    def arm_rows(self, arm: str) -> list[dict[str, Any]]:
        """The rows of one arm, by iteration."""
        return [r for r in self.rows if r["arm"] == arm]

    def outcomes(self, arm: str, iteration: int) -> EpisodeOutcomes:
        """The stored per-episode evaluation of one arm at one iteration."""
        path = _iter_dir(self.out_dir, arm, iteration) / "evaluation.json"
        return EpisodeOutcomes.from_dict(_read_json(path))

    def requested(self, arm: str, iteration: int) -> FloatArray | None:
        """The starts requested after evaluating ``iteration`` (None if none)."""
        path = _iter_dir(self.out_dir, arm, iteration) / "requested.json"
        if not path.exists():
            return None
        return np.asarray(_read_json(path)["starts"], dtype=np.float64)


def _fresh(path: Path) -> Path:
    """``path`` with any leftover of an interrupted run removed (only under DIR/arms)."""
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
    return path


def _relative(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` when inside it (rows stay valid if DIR moves), else absolute.

    (A relative path outside ``root`` would be read back as inside it.)
    """
    try:
        return str(path.resolve().relative_to(root.resolve()))
    except ValueError:
        return str(path.resolve())


def _iter_dir(out: Path, arm: str, iteration: int) -> Path:
    return out / "arms" / arm / f"iteration-{iteration}"


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        msg = f"{path}: missing (not a refine output directory?)"
        raise PipelineError(msg) from err
    except json.JSONDecodeError as err:
        msg = f"{path}: line {err.lineno}: invalid JSON: {err.msg}"
        raise PipelineError(msg) from err


def _write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)


REQUEST_INSTRUCTIONS = (
    "Place the robot at each requested start pose (components named in 'pose_names', "
    "metres and radians), tele-operate it to the docking position and record the run as "
    "MCAP with the same topics as the dataset. Name each recording '<id>.mcap'. Then run "
    "the same 'dockrl refine' command again with '--add FILE...' to ingest them and continue."
)


class Refiner:
    """Runs the loop for a base dataset; state lives in ``out_dir/state.json``."""

    def __init__(self, stages: RefineStages, config: RefineConfig, out_dir: Path | str) -> None:
        self.stages = stages
        self.config = config
        self.out = Path(out_dir)
        self.state: dict[str, Any] = {}
        self.progress: Callable[[str], None] = lambda _msg: None

    @property
    def arms(self) -> tuple[str, ...]:
        """The arms this run compares."""
        return (TARGETED, CONTROL) if self.config.control else (TARGETED,)

    # --- public entry points ------------------------------------------------
    def run(self, dataset: Path | str, revision: str) -> RefineResult:
        """Start from ``dataset`` (a local directory of ``revision``) and loop.

        If ``out_dir`` holds the same run (same base revision and config), it
        continues where it stopped: an interrupted run goes on, a finished one
        returns its result, one waiting for demonstrations returns the request.
        """
        if (self.out / STATE_FILE).exists():
            return self._continue(revision)
        base = Path(dataset).resolve()  # the state must not depend on the working directory
        self.state = {
            "config": self.config.to_dict(),
            "workspace": self.stages.workspace.to_dict(),
            "base": {"dataset": str(base), "revision": revision},
            "iteration": 0,
            "status": "running",
            "stop_reason": "",
            "rows": [],
            "pending": None,
            "arms": {
                a: {"dataset": str(base), "revision": revision, "demos": 0} for a in self.arms
            },
        }
        self._save()
        return self._loop()

    def _continue(self, revision: str) -> RefineResult:
        path = self.out / STATE_FILE
        state = _read_json(path)
        same = (
            state.get("base", {}).get("revision") == revision
            and state.get("config") == self.config.to_dict()
        )
        if not same:
            msg = f"{path}: a different refine run (base or settings) exists here; use a new --out"
            raise PipelineError(msg)
        self.state = state
        if state.get("status") == "done":
            return self._result()
        if state.get("status") == "awaiting_demos":
            result = self._result()
            result.request_file = (
                self.out / "requests" / f"iteration-{state['pending']['iteration']}.json"
            )
            return result
        self.progress(f"continuing the interrupted run in {self.out}")
        return self._loop()

    def resume(self, recordings: Sequence[Path]) -> RefineResult:
        """Add the operator's recordings for the pending request and continue."""
        self.state = _read_json(self.out / STATE_FILE)
        pending = self.state.get("pending")
        if self.state.get("status") != "awaiting_demos" or not pending:
            msg = f"{self.out / STATE_FILE}: status: no demonstrations were requested"
            raise PipelineError(msg)
        files = [Path(p) for p in recordings]
        for f in files:
            if not (f.is_file() or (f / "metadata.yaml").is_file()):  # a file or a bag dir
                msg = f"{f}: --add: no such recording"
                raise PipelineError(msg)
        by_arm = self._assign(files, pending)
        self._add(by_arm, pending)
        return self._loop()

    # --- the loop -------------------------------------------------------------
    def _loop(self) -> RefineResult:
        cfg = self.config
        while True:
            pending = self.state.get("pending")
            if pending is None:  # evaluate the current iteration, then request demos
                k = int(self.state["iteration"])
                evals = self._evaluate(k)
                reason = self._stop_reason(k, evals[TARGETED])
                if reason:
                    self.state.update(status="done", stop_reason=reason, pending=None)
                    self._save()
                    return self._result()
                requests = self._requests(k, self._next_batch_size(), evals[TARGETED])
                pending = {
                    "iteration": k + 1,
                    "requests": {a: s.tolist() for a, s in requests.items()},
                    "added": [],
                }
                self.state["pending"] = pending
                if self.stages.collect is None:
                    path = self._write_request(pending)
                    self.state["status"] = "awaiting_demos"
                    self._save()
                    result = self._result()
                    result.request_file = path
                    return result
                self._save()
            if self.stages.collect is None:  # pragma: no cover - resume() handles this state
                msg = f"{self.out / STATE_FILE}: demonstrations are pending; use --add"
                raise PipelineError(msg)
            k1 = int(pending["iteration"])
            by_arm = {}
            for arm, starts in pending["requests"].items():
                self.progress(f"{arm}: recording {len(starts)} demonstrations (iteration {k1})")
                rec_dir = _fresh(_iter_dir(self.out, arm, k1) / "recordings")
                seed = derive_seed(cfg.seed, k1, self.arms.index(arm), 7)
                poses = np.asarray(starts, dtype=np.float64)
                by_arm[arm] = list(self.stages.collect(poses, rec_dir, seed))
            # a simulated operator may fail from some starts: every arm keeps the same count
            n_kept = min(len(files) for files in by_arm.values())
            self._add({arm: files[:n_kept] for arm, files in by_arm.items()}, pending)

    def _evaluate(self, k: int) -> dict[str, EpisodeOutcomes]:
        """Train and evaluate every arm at iteration ``k`` (shared when revisions agree)."""
        cfg = self.config
        eval_seed = derive_seed(cfg.seed, k, 1)
        done: dict[str, tuple[str, EpisodeOutcomes]] = {}
        out: dict[str, EpisodeOutcomes] = {}
        rows = [r for r in self.state["rows"] if r["iteration"] != k]
        for arm in self.arms:
            st = self.state["arms"][arm]
            d = _iter_dir(self.out, arm, k)
            if st["revision"] in done:
                policy, res = done[st["revision"]]
            else:
                self.progress(f"{arm}: training on {st['revision']} (iteration {k})")
                policy_dir = _fresh(d / "policy")
                policy = str(self.stages.train(Path(st["dataset"]), policy_dir, cfg.seed))
                self.progress(f"{arm}: evaluating {cfg.eval_episodes} episodes (iteration {k})")
                res = self.stages.evaluate(Path(policy), cfg.eval_episodes, eval_seed)
                done[st["revision"]] = (policy, res)
            _write_json(d / "evaluation.json", {**res.to_dict(), "seed": eval_seed})
            summary = self.stages.summarize(Path(st["dataset"]))
            rel = _relative(Path(policy), self.out)
            rows.append(
                evaluation_row(arm, k, st["revision"], st["demos"], summary, res, rel)
                | {"eval_seed": eval_seed, "dataset": _relative(Path(st["dataset"]), self.out)}
            )
            out[arm] = res
        self.state["rows"] = rows
        self._save()
        return out

    def _stop_reason(self, k: int, targeted: EpisodeOutcomes) -> str:
        cfg = self.config
        rate = targeted.count("success") / len(targeted.outcomes)
        if rate >= cfg.target_success:
            return f"target success {cfg.target_success:g} reached ({rate:.3g})"
        if k >= cfg.iterations:
            return f"iteration budget {cfg.iterations} used"
        if self._next_batch_size() == 0:
            return f"demonstration budget {cfg.max_demos} used"
        return ""

    def _next_batch_size(self) -> int:
        cfg = self.config
        if cfg.max_demos is None:
            return cfg.demos_per_iteration
        used = int(self.state["arms"][TARGETED]["demos"])
        return max(0, min(cfg.demos_per_iteration, cfg.max_demos - used))

    def _requests(self, k: int, n: int, targeted: EpisodeOutcomes) -> dict[str, FloatArray]:
        """Targeted starts from the failure regions; control starts uniform; same count."""
        cfg, ws = self.config, self.stages.workspace
        cells = cfg.cells[: ws.ndim] + (1,) * max(0, ws.ndim - len(cfg.cells))
        rng = np.random.default_rng(derive_seed(cfg.seed, k, 2))
        out = {TARGETED: target_starts(targeted.failed_starts(), n, ws, cells, rng)}
        if cfg.control:
            out[CONTROL] = ws.sample_uniform(n, np.random.default_rng(derive_seed(cfg.seed, k, 3)))
        for arm, starts in out.items():
            _write_json(_iter_dir(self.out, arm, k) / "requested.json", {"starts": starts.tolist()})
        return out

    def _write_request(self, pending: dict[str, Any]) -> Path:
        k = pending["iteration"]
        names = self.stages.workspace.names
        items = [
            {
                "id": f"iteration-{k}-{arm}-{i:02d}",
                "arm": arm,
                "start": dict(zip(names, s, strict=True)),
            }
            for arm, starts in pending["requests"].items()
            for i, s in enumerate(starts)
        ]
        path = self.out / "requests" / f"iteration-{k}.json"
        _write_json(
            path,
            {
                "iteration": k,
                "instructions": REQUEST_INSTRUCTIONS,
                "pose_names": list(names),
                "requests": items,
            },
        )
        return path

    def _assign(self, files: list[Path], pending: dict[str, Any]) -> dict[str, list[Path]]:
        """Recordings named ``iteration-<k>-control-*`` go to the control arm, others targeted."""
        k = pending["iteration"]
        control_prefix = f"iteration-{k}-{CONTROL}-"
        by_arm: dict[str, list[Path]] = {a: [] for a in pending["requests"]}
        for f in files:
            arm = CONTROL if f.name.startswith(control_prefix) else TARGETED
            if arm not in by_arm:
                msg = f"{f}: --add: no {arm} demonstrations were requested"
                raise PipelineError(msg)
            by_arm[arm].append(f)
        for arm, got in by_arm.items():
            if not got:
                msg = (
                    f"--add: {arm}: no recordings for this arm (name them "
                    f"iteration-{k}-{arm}-NN.mcap, see requests/iteration-{k}.json)"
                )
                raise PipelineError(msg)
        return by_arm

    def _add(self, by_arm: dict[str, list[Path]], pending: dict[str, Any]) -> None:
        """Ingest, discretize, merge and commit each arm's new demonstrations."""
        k = int(pending["iteration"])
        base = Path(self.state["base"]["dataset"])
        added = pending.setdefault("added", [])
        for arm, files in by_arm.items():
            st = self.state["arms"][arm]
            if arm in added:  # committed before an interruption
                continue
            if not files:
                self.progress(f"{arm}: no demonstrations recorded (iteration {k})")
                continue
            d = _iter_dir(self.out, arm, k)
            self.progress(f"{arm}: ingesting {len(files)} recordings (iteration {k})")
            raw = self.stages.ingest(files, base, _fresh(d / "ingested"))
            disc = self.stages.discretize(raw, base, _fresh(d / "discretized"))
            merged = self.stages.merge(Path(st["dataset"]), disc, _fresh(d / "dataset"))
            lineage = {
                "parent": st["revision"],
                "stage": "refine",
                "params": {
                    "arm": arm,
                    "iteration": k,
                    "demos": len(files),
                    "seed": self.config.seed,
                    "cells": list(self.config.cells),
                    "starts": pending["requests"][arm],
                    **self.config.params,
                },
                "inputs": [str(f) for f in files],
            }
            rev = self.stages.commit(merged, arm, f"iteration-{k}", st["revision"], lineage)
            st.update(dataset=str(merged), revision=rev, demos=int(st["demos"]) + len(files))
            added.append(arm)
            self._save()
        self.state.update(iteration=k, pending=None, status="running")
        self._save()

    def _save(self) -> None:
        _write_json(self.out / STATE_FILE, self.state)

    def _result(self) -> RefineResult:
        return RefineResult(
            out_dir=self.out,
            status=self.state["status"],
            stop_reason=self.state["stop_reason"],
            rows=list(self.state["rows"]),
            config=self.config,
        )


def load_config(out_dir: Path | str) -> RefineConfig:
    """The configuration of an existing refine run (for ``--add``)."""
    return RefineConfig.from_dict(_read_json(Path(out_dir) / STATE_FILE)["config"])
