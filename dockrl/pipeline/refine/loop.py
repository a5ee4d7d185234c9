"""The incremental refinement loop (paper Section 6, automated).

From a dataset revision, repeat: train -> evaluate on a fixed held-out set
of start poses -> ask each *arm* for ``k`` new demonstrations by its
strategy (:mod:`dockrl.pipeline.refine.strategies`: ``takeover`` where its
policy went wrong, ``failed-starts`` in the densest failure regions,
``random`` uniform starts, the control arm) -> ingest and discretize them
-> merge and commit a new revision tagged ``<arm>-iteration-<k>`` ->
retrain; stop when every arm reached the target success rate, after a
budget of iterations, or of demonstrations. All arms start from the same
revision and every evaluation (every arm, every iteration) runs on the same
held-out starts with the same seed (common random numbers), so a curve
changes only because the policy changed and the arms are compared pair by
pair (:func:`dockrl.pipeline.refine.outcomes.paired_columns`).

The stages are injected (:class:`RefineStages`), so the loop is tested with
fakes and wired to the real simulator, tele-operator, ingest, discretize,
train and hub by :func:`dockrl.pipeline.refine.docking.build_docking_refiner`.
Without a ``collect`` stage (a real robot) the loop writes the requests
(start or take-over poses; for take-over also the perceived state and a
picture of the failed path) to ``DIR/requests/iteration-<k>.json`` and
pauses; :meth:`Refiner.resume` takes the operator's recordings and
continues. All progress is kept in ``DIR/state.json``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import PipelineError, RunsNeeded
from dockrl.io.jsonio import write_json
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.options import CONTROL_ARM, RefineConfig
from dockrl.pipeline.refine.outcomes import (
    OUTCOMES,
    DatasetSummary,
    EpisodeOutcomes,
    EpisodePath,
    demos_to_target,
    evaluation_row,
    paired_columns,
)
from dockrl.pipeline.refine.outdir import (
    STATE_FILE,
    check_out_dir,
    fresh,
    iter_dir,
    read_json,
    recording_under,
    relative,
)
from dockrl.pipeline.refine.requests import (
    Describe,
    assign_recordings,
    write_request_file,
)
from dockrl.pipeline.refine.strategies import (
    FAILED_STARTS,
    RANDOM,
    STRATEGIES,
    TAKEOVER,
    PlanContext,
    PoseMap,
    Request,
    identity,
    plan_requests,
)
from dockrl.progress import Progress, emit, say

__all__ = [
    "CONTROL_ARM",
    "FAILED_STARTS",
    "OUTCOMES",
    "RANDOM",
    "STRATEGIES",
    "TAKEOVER",
    "DatasetSummary",
    "EpisodeOutcomes",
    "EpisodePath",
    "RefineConfig",
    "RefineResult",
    "RefineStages",
    "Refiner",
    "Request",
    "RunsNeeded",
    "derive_seed",
    "load_config",
]

FloatArray = NDArray[np.float64]
#: (recordings, out_dir, seed) -> [(recording, index of the request it answers)]
Collect = Callable[[Sequence[Request], Path, int], list[tuple[Path, int]]]


@dataclass
class RefineStages:
    """The injected stages; paths in, paths out.

    - ``train(dataset, out_dir, seed) -> policy_dir``
    - ``evaluate(policy_dir, n_episodes, seed, poses) -> EpisodeOutcomes``:
      ``poses`` (n, p) are the held-out start poses (None the first time:
      the stage draws them from ``seed`` and returns them as ``poses``);
      failed episodes should come with their paths (take-over needs them)
    - ``collect(requests, out_dir, seed) -> [(recording, request index)]``
      or None for a human operator (the loop then writes a request file and
      pauses)
    - ``ingest(recordings, reference_dataset, out_dir) -> dataset`` (the
      reference gives the topic map)
    - ``discretize(dataset, reference_dataset, out_dir) -> dataset`` (the
      reference gives the discretizer spec)
    - ``merge(base, addition, out_dir, provenance) -> dataset``;
      ``provenance`` maps a recording's file name to what the dataset's
      ``meta/dockrl.json`` keeps for its episode
    - ``summarize(dataset) -> DatasetSummary``
    - ``commit(dataset, arm, tag, parent_revision, lineage) -> revision`` (the
      store decides where each arm's revisions go; ``tag`` is ``iteration-<k>``)
    - ``to_pose`` / ``to_start``: workspace coordinates <-> env poses;
      ``pose_names`` name the pose components (default: the workspace's)
    - ``describe(request, path, dir)``: extra fields of a human request (e.g.
      a picture of the failed path written into ``dir``)
    """

    train: Callable[[Path, Path, int], Path]
    evaluate: Callable[[Path, int, int, FloatArray | None], EpisodeOutcomes]
    ingest: Callable[[Sequence[Path], Path, Path], Path]
    discretize: Callable[[Path, Path, Path], Path]
    merge: Callable[[Path, Path, Path, dict[str, dict[str, Any]]], Path]
    summarize: Callable[[Path], DatasetSummary]
    commit: Callable[[Path, str, str, str | None, dict[str, Any]], str]
    workspace: Workspace
    collect: Collect | None = None
    to_pose: PoseMap = identity
    to_start: PoseMap = identity
    pose_names: tuple[str, ...] | None = None
    describe: Describe | None = None
    #: take-over requests carry the episode's action / state prefix (PlanContext.prefix)
    takeover_prefix: bool = False


def derive_seed(*parts: int) -> int:
    """A 31-bit seed derived from integers (stable across runs and platforms).

    >>> derive_seed(0, 1) == derive_seed(0, 1) != derive_seed(0, 2)
    True
    """
    return int(np.random.SeedSequence(list(parts)).generate_state(1)[0] & 0x7FFFFFFF)


@dataclass
class RefineResult:
    """What the loop did: rows per (arm, iteration), why it stopped, where things are."""

    out_dir: Path
    status: str
    stop_reason: str
    rows: list[dict[str, Any]]
    config: RefineConfig
    request_file: Path | None = None
    #: the policy to record runs of on the robot (status ``awaiting_runs``)
    runs_policy: Path | None = None

    def path(self, value: str) -> Path:
        """A row's ``policy`` / ``dataset`` entry as a path (relative ones are in ``out_dir``)."""
        p = Path(value)
        return p if p.is_absolute() else self.out_dir / p

    @property
    def arms(self) -> list[str]:
        """The arms with rows, in the order they ran."""
        return list(dict.fromkeys(r["arm"] for r in self.rows))

    def arm_rows(self, arm: str) -> list[dict[str, Any]]:
        """The rows of one arm, by iteration."""
        return [r for r in self.rows if r["arm"] == arm]

    def demos_to_target(self, arm: str) -> int | None:
        """Demonstrations added when ``arm`` first reached the target (None: never)."""
        return demos_to_target(self.arm_rows(arm), self.config.target_success)

    def outcomes(self, arm: str, iteration: int) -> EpisodeOutcomes:
        """The stored per-episode evaluation of one arm at one iteration."""
        path = iter_dir(self.out_dir, arm, iteration) / "evaluation.json"
        return EpisodeOutcomes.from_dict(read_json(path))

    def requests(self, arm: str, iteration: int) -> list[Request]:
        """The requests made after evaluating ``iteration`` (empty if none)."""
        path = iter_dir(self.out_dir, arm, iteration) / "requested.json"
        if not path.exists():
            return []
        return [Request.from_dict(r) for r in read_json(path)["requests"]]

    def requested(self, arm: str, iteration: int) -> FloatArray | None:
        """The requested starts (workspace coordinates) after ``iteration`` (None if none)."""
        reqs = self.requests(arm, iteration)
        if not reqs:
            return None
        return np.asarray([r.start for r in reqs], dtype=np.float64)


class Refiner:
    """Runs the loop for a base dataset; state lives in ``out_dir/state.json``."""

    def __init__(self, stages: RefineStages, config: RefineConfig, out_dir: Path | str) -> None:
        self.stages = stages
        self.config = config
        self.out = Path(out_dir)
        self.state: dict[str, Any] = {}
        self.progress: Progress | None = None  # dockrl.progress events (stage "refine")

    @property
    def arms(self) -> tuple[str, ...]:
        """The arms this run compares."""
        return self.config.arms

    # --- public entry points ------------------------------------------------
    def run(self, dataset: Path | str, revision: str, *, overwrite: bool = False) -> RefineResult:
        """Start from ``dataset`` (a local directory of ``revision``) and loop.

        If ``out_dir`` holds the same run (same base revision and config), it
        continues where it stopped: an interrupted run goes on, a finished one
        returns its result, one waiting for demonstrations returns the request.
        Any other non-empty ``out_dir`` is refused (:func:`check_out_dir`);
        ``overwrite`` replaces whatever is there (a refine run too) by a new run.
        """
        check_out_dir(self.out, overwrite)
        if overwrite:
            fresh(self.out)
        elif (self.out / STATE_FILE).is_file():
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
            "heldout": None,
            "arms": {
                a: {"dataset": str(base), "revision": revision, "demos": 0} for a in self.arms
            },
        }
        self._save()
        return self._loop()

    def _continue(self, revision: str) -> RefineResult:
        path = self.out / STATE_FILE
        state = read_json(path)
        same = (
            state.get("base", {}).get("revision") == revision
            and state.get("config") == self.config.to_dict()
        )
        if not same:
            msg = f"{path}: a different refine run (base or settings) exists here; "
            msg += "use a new out_dir, or overwrite=True to replace it"
            raise PipelineError(msg)
        self.state = state
        if state.get("status") == "done":
            return self._result()
        if state.get("status") == "awaiting_runs":
            return self._runs_result()
        if state.get("status") == "awaiting_demos":
            result = self._result()
            result.request_file = (
                self.out / "requests" / f"iteration-{state['pending']['iteration']}.json"
            )
            return result
        say(self.progress, "refine", f"continuing the interrupted run in {self.out}")
        return self._loop()

    def resume(self, recordings: Sequence[Path]) -> RefineResult:
        """Add the operator's recordings for the pending request and continue."""
        self.state = read_json(self.out / STATE_FILE)
        pending = self.state.get("pending")
        if self.state.get("status") != "awaiting_demos" or not pending:
            msg = f"{self.out / STATE_FILE}: status: no demonstrations were requested"
            raise PipelineError(msg)
        files = [Path(p) for p in recordings]
        for f in files:
            if not (f.is_file() or (f / "metadata.yaml").is_file()):  # a file or a bag dir
                msg = f"{f}: recordings: no such recording"
                raise PipelineError(msg)
        self._add(assign_recordings(files, pending), pending)
        return self._loop()

    def resume_runs(self) -> RefineResult:
        """Continue a run paused for robot runs (the evaluate stage now has them)."""
        self.state = read_json(self.out / STATE_FILE)
        status = self.state.get("status")
        if status != "awaiting_runs":
            msg = f"{self.out / STATE_FILE}: status: no runs were requested (status {status})"
            raise PipelineError(msg)
        self.state["status"] = "running"
        return self._loop()

    def _runs_result(self) -> RefineResult:
        result = self._result()
        result.runs_policy = self.out / self.state["awaiting_runs"]["policy"]
        return result

    # --- the loop -------------------------------------------------------------
    def _loop(self) -> RefineResult:
        while True:
            pending = self.state.get("pending")
            if pending is None:  # evaluate the current iteration, then request demos
                step = self._evaluate_and_request()
                if isinstance(step, RefineResult):  # done, or paused for runs or demos
                    return step
                pending = step
            if self.stages.collect is None:  # pragma: no cover - resume() handles this state
                msg = f"{self.out / STATE_FILE}: demonstrations are pending; pass their recordings"
                raise PipelineError(msg)
            self._add(self._collect(pending, self.stages.collect), pending)

    def _evaluate_and_request(self) -> RefineResult | dict[str, Any]:
        """Evaluate the current iteration and plan the next requests: the pending
        requests, or the result when the loop stops or pauses (robot runs; a human's
        demonstrations, after writing the request file)."""
        cfg = self.config
        k = int(self.state["iteration"])
        evals = self._evaluate_or_pause(k)
        if evals is None:  # paused for robot runs of the new policy
            return self._runs_result()
        emit(self.progress, "refine", unit="iterations", done=k, total=cfg.iterations,
             message=f"iteration {k} evaluated")  # fmt: skip
        reason = self._stop_reason(k, evals)
        if reason:
            self.state.update(status="done", stop_reason=reason, pending=None)
            self._save()
            return self._result()
        requests = self._requests(k, self._next_batch_size(), evals)
        pending = {
            "iteration": k + 1,
            "requests": {a: [r.to_dict() for r in rs] for a, rs in requests.items()},
            "added": [],
        }
        self.state["pending"] = pending
        if self.stages.collect is None:
            path = write_request_file(
                self.out,
                pending,
                evals,
                workspace=self.stages.workspace,
                pose_names=self.stages.pose_names,
                describe=self.stages.describe,
            )
            self.state["status"] = "awaiting_demos"
            self._save()
            result = self._result()
            result.request_file = path
            return result
        self._save()
        return pending

    def _collect(
        self, pending: dict[str, Any], collect: Collect
    ) -> dict[str, list[tuple[Path, int | None]]]:
        """Each arm's recordings of its pending requests; a simulated operator may
        fail from some poses: every arm keeps the same count."""
        k1 = int(pending["iteration"])
        by_arm: dict[str, list[tuple[Path, int | None]]] = {}
        for arm, reqs in pending["requests"].items():
            say(
                self.progress,
                "refine",
                f"{arm}: recording {len(reqs)} demonstrations (iteration {k1})",
            )
            rec_dir = fresh(iter_dir(self.out, arm, k1) / "recordings")
            seed = derive_seed(self.config.seed, k1, STRATEGIES.index(arm), 7)
            got = collect([Request.from_dict(r) for r in reqs], rec_dir, seed)
            by_arm[arm] = [(Path(f), int(i)) for f, i in got]
        n_kept = min(len(files) for files in by_arm.values())
        return {arm: files[:n_kept] for arm, files in by_arm.items()}

    def _evaluate(self, k: int) -> dict[str, EpisodeOutcomes]:
        """Train and evaluate every arm at iteration ``k`` on the held-out starts.

        Arms at the same revision share one training and evaluation; every
        evaluation uses the same seed and start poses (common random numbers).
        """
        cfg = self.config
        eval_seed = derive_seed(cfg.seed, 1)
        done: dict[str, tuple[str, EpisodeOutcomes]] = {}
        out: dict[str, EpisodeOutcomes] = {}
        for arm in self.arms:
            st = self.state["arms"][arm]
            d = iter_dir(self.out, arm, k)
            if st["revision"] in done:
                policy, res = done[st["revision"]]
            else:
                policy = self._policy(arm, k)
                say(
                    self.progress,
                    "refine",
                    f"{arm}: evaluating {cfg.eval_episodes} episodes (iteration {k})",
                )
                held = self.state.get("heldout")
                poses = None if held is None else np.asarray(held, dtype=np.float64)
                res = self.stages.evaluate(Path(policy), cfg.eval_episodes, eval_seed, poses)
                if held is None and res.poses is not None:
                    self.state["heldout"] = res.poses.tolist()
                done[st["revision"]] = (policy, res)
            write_json(d / "evaluation.json", {**res.to_dict(), "seed": eval_seed})
            out[arm] = res
        rows = [r for r in self.state["rows"] if r["iteration"] != k]
        control = cfg.control_arm
        for arm in self.arms:
            st = self.state["arms"][arm]
            policy = done[st["revision"]][0]
            summary = self.stages.summarize(Path(st["dataset"]))
            rel = relative(Path(policy), self.out)
            row = evaluation_row(arm, k, st["revision"], st["demos"], summary, out[arm], rel)
            row |= {"eval_seed": eval_seed, "dataset": relative(Path(st["dataset"]), self.out)}
            if control is not None and arm != control:
                row |= paired_columns(out[arm], out[control], control)
            rows.append(row)
        self.state["rows"] = rows
        self._save()
        return out

    def _evaluate_or_pause(self, k: int) -> dict[str, EpisodeOutcomes] | None:
        """:meth:`_evaluate`, or None after saving status ``awaiting_runs`` (a robot)."""
        try:
            evals = self._evaluate(k)
        except RunsNeeded as need:
            waiting = {"iteration": k, "policy": relative(need.policy, self.out)}
            self.state.update(status="awaiting_runs", awaiting_runs=waiting)
            self._save()
            return None
        self.state.pop("awaiting_runs", None)
        return evals

    def _policy(self, arm: str, k: int) -> str:
        """Train ``arm``'s policy of iteration ``k`` (kept when the loop paused for its runs)."""
        st, d = self.state["arms"][arm], iter_dir(self.out, arm, k)
        waiting = self.state.get("awaiting_runs") or {}
        if waiting.get("iteration") == k and (d / "policy" / "config.json").is_file():
            return str(d / "policy")
        say(self.progress, "refine", f"{arm}: training on {st['revision']} (iteration {k})")
        return str(self.stages.train(Path(st["dataset"]), fresh(d / "policy"), self.config.seed))

    def _stop_reason(self, k: int, evals: dict[str, EpisodeOutcomes]) -> str:
        cfg = self.config
        rates = {a: ev.success_rate for a, ev in evals.items()}
        if cfg.stop_at_target and all(r >= cfg.target_success for r in rates.values()):
            got = ", ".join(f"{a} {r:.3g}" for a, r in rates.items())
            return f"target success {cfg.target_success:g} reached ({got})"
        if k >= cfg.iterations:
            return f"iteration budget {cfg.iterations} used"
        if self._next_batch_size() == 0:
            return f"demonstration budget {cfg.max_demos} used"
        return ""

    def _next_batch_size(self) -> int:
        cfg = self.config
        if cfg.max_demos is None:
            return cfg.demos_per_iteration
        used = max(int(self.state["arms"][a]["demos"]) for a in self.arms)
        return max(0, min(cfg.demos_per_iteration, cfg.max_demos - used))

    def _requests(
        self, k: int, n: int, evals: dict[str, EpisodeOutcomes]
    ) -> dict[str, list[Request]]:
        """Each arm's requests by its strategy, from its own evaluation; seeded per strategy."""
        cfg, ws = self.config, self.stages.workspace
        cells = cfg.cells[: ws.ndim] + (1,) * max(0, ws.ndim - len(cfg.cells))
        out = {}
        for arm in self.arms:
            ctx = PlanContext(
                workspace=ws,
                cells=cells,
                rng=np.random.default_rng(derive_seed(cfg.seed, k, 2, STRATEGIES.index(arm))),
                back=cfg.takeover_back,
                to_pose=self.stages.to_pose,
                to_start=self.stages.to_start,
                prefix=self.stages.takeover_prefix,
            )
            out[arm] = plan_requests(arm, n, evals[arm], ctx)
            write_json(
                iter_dir(self.out, arm, k) / "requested.json",
                {"requests": [r.to_dict() for r in out[arm]]},
            )
        return out

    def _add(
        self, by_arm: dict[str, list[tuple[Path, int | None]]], pending: dict[str, Any]
    ) -> None:
        """Ingest, discretize, merge and commit each arm's new demonstrations."""
        k = int(pending["iteration"])
        base = Path(self.state["base"]["dataset"])
        added = pending.setdefault("added", [])
        for arm, got in by_arm.items():
            st = self.state["arms"][arm]
            if arm in added:  # committed before an interruption
                continue
            if not got:
                say(self.progress, "refine", f"{arm}: no demonstrations recorded (iteration {k})")
                continue
            files = [f for f, _ in got]
            reqs = pending["requests"][arm]
            provenance = {
                f.name: {
                    "strategy": arm,
                    **(reqs[i]["provenance"] if i is not None else {}),
                    "arm": arm,
                    "iteration": k,
                    **({"request": f"iteration-{k}-{arm}-{i:02d}"} if i is not None else {}),
                    **recording_under(f, self.out),
                }
                for f, i in got
            }
            d = iter_dir(self.out, arm, k)
            say(
                self.progress, "refine", f"{arm}: ingesting {len(files)} recordings (iteration {k})"
            )
            raw = self.stages.ingest(files, base, fresh(d / "ingested"))
            disc = self.stages.discretize(raw, base, fresh(d / "discretized"))
            merged = self.stages.merge(Path(st["dataset"]), disc, fresh(d / "dataset"), provenance)
            lineage = {
                "parent": st["revision"],
                "stage": "refine",
                "params": {
                    "arm": arm,
                    "strategy": arm,
                    "iteration": k,
                    "demos": len(files),
                    "seed": self.config.seed,
                    "cells": list(self.config.cells),
                    "poses": [reqs[i]["pose"] for _, i in got if i is not None],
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
        write_json(self.out / STATE_FILE, self.state)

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
    return RefineConfig.from_dict(read_json(Path(out_dir) / STATE_FILE)["config"])
