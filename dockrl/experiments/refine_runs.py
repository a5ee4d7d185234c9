"""Refine runs as experiments: one seed = fresh base demonstrations + a whole refine run.

:func:`run_refine_seed` records ``base_demos`` demonstrations with the
simulated tele-operator (seeded), ingests and discretizes them and runs
``dockrl refine`` with every arm of :class:`RefineExperiment` on one
held-out set of evaluation starts for the whole budget; it returns per arm
the success / false-positive curves against demonstrations added, the
demonstrations to the target and the final per-episode outcomes.
:func:`summarize_seeds` combines seeds: mean final success with a 95% t
interval over seeds, ``demos_to_target`` (mean over the seeds that reached
it, and per seed), and the paired difference of every arm to ``random``
(per seed on the same starts; mean with a t interval over seeds, and
Newcombe's interval over all pooled pairs).

Both functions are pure in their arguments (the seed decides everything),
so seeds can run on any executor (``bench/refine_targeting.py``,
``dockrl sweep``) with identical results.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dockrl.errors import ConfigError
from dockrl.evaluation.metrics import mean_interval, paired_difference
from dockrl.pipeline.refine.strategies import RANDOM, check_strategies
from dockrl.training.hyperparameters import TRIALS


@dataclass(frozen=True)
class RefineExperiment:
    """What one refine experiment runs (every seed the same settings)."""

    env: str = "dock-forward"
    base_demos: int = 9
    iterations: int = 6
    demos_per_iteration: int = 5
    eval_episodes: int = 200
    arms: tuple[str, ...] = ("takeover", "random")
    target_success: float = 0.9
    takeover_back: int = 3
    activation: str = "gaussian"
    trials: int = TRIALS
    perception: str = "analytic"
    cells: tuple[int, ...] = (4, 4, 3)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "arms", check_strategies(self.arms, "experiment: arms"))
        for name in ("base_demos", "demos_per_iteration", "eval_episodes", "trials"):
            if int(getattr(self, name)) < 1:
                msg = f"experiment: {name}: must be >= 1, got {getattr(self, name)!r}"
                raise ConfigError(msg)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        d = asdict(self)
        d["arms"], d["cells"] = list(self.arms), list(self.cells)
        return d

    @property
    def budget(self) -> int:
        """Demonstrations an arm may add in all."""
        return self.iterations * self.demos_per_iteration


def run_refine_seed(
    exp: RefineExperiment, seed: int, workdir: Path | None = None
) -> dict[str, Any]:
    """One seed of ``exp`` (see the module docstring); ``workdir`` keeps the files."""
    if workdir is not None:
        return _run(exp, seed, Path(workdir))
    with tempfile.TemporaryDirectory(prefix=f"dockrl-refine-{seed}-") as tmp:
        return _run(exp, seed, Path(tmp))


def _run(exp: RefineExperiment, seed: int, root: Path) -> dict[str, Any]:
    from dockrl.pipeline.refine.docking_run import run_refine
    from dockrl.pipeline.refine.loop import RefineConfig
    from dockrl.pipeline.refine.options import RefineOptions
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

    options = TeleopOptions(n_episodes=exp.base_demos, seed=seed, until_kept=True, overwrite=True)
    rep = record_demonstrations(exp.env, root / "base-rec", options)
    ingest(rep.files, rep.topic_map, root / "base-raw", IngestOptions(workers=0))
    base = discretize_dataset(root / "base-raw", root / "base", exp.env, coverage=False).output
    cfg = RefineConfig(
        iterations=exp.iterations,
        demos_per_iteration=exp.demos_per_iteration,
        eval_episodes=exp.eval_episodes,
        target_success=exp.target_success,
        seed=seed,
        arms=exp.arms,
        takeover_back=exp.takeover_back,
        stop_at_target=False,
        cells=exp.cells,
    )
    refine_options = RefineOptions(
        env=exp.env,
        repo=f"bench/seed-{seed}",
        activation=exp.activation,
        perception=exp.perception,
        trials=exp.trials,
    )
    result, _ = run_refine(base, root / "refine", cfg, refine_options, hub=root / "hub")
    arms: dict[str, Any] = {}
    for arm in exp.arms:
        rows = result.arm_rows(arm)
        last = result.outcomes(arm, rows[-1]["iteration"])
        takeovers = [
            r.provenance.get("reason")
            for k in range(len(rows))
            for r in result.requests(arm, k)
            if r.strategy == "takeover"
        ]
        arms[arm] = {
            "demos_added": [r["demos_added"] for r in rows],
            "success": [r["success_rate"] for r in rows],
            "false_positive": [r["false_positive_rate"] for r in rows],
            "aborted": [r["aborted_rate"] for r in rows],
            "coverage": [r["coverage"] for r in rows],
            "demos_to_target": result.demos_to_target(arm),
            "final_outcomes": list(last.outcomes),
            "takeover_reasons": {
                reason: takeovers.count(reason) for reason in sorted({str(t) for t in takeovers})
            },
        }
    return {"seed": seed, "base_demos_kept": len(rep.files), "arms": arms}


def _arm_stats(values: list[float]) -> dict[str, Any]:
    mean, lo, hi = mean_interval(values)
    return {"mean": mean, "ci95": [lo, hi], "per_seed": values}


def summarize_seeds(exp: RefineExperiment, per_seed: list[dict[str, Any]]) -> dict[str, Any]:
    """Combine :func:`run_refine_seed` results (see the module docstring)."""
    out: dict[str, Any] = {
        "final_success": {},
        "final_false_positive": {},
        "demos_to_target": {},
        "paired_difference": {},
        "paired_difference_false_positive": {},
    }
    for arm in exp.arms:
        seeds = [s["arms"][arm] for s in per_seed]
        out["final_success"][arm] = _arm_stats([a["success"][-1] for a in seeds])
        out["final_false_positive"][arm] = _arm_stats([a["false_positive"][-1] for a in seeds])
        reached = [a["demos_to_target"] for a in seeds]
        got = [int(r) for r in reached if r is not None]
        # a seed that never reached the target counts as one batch past the budget
        censored = [exp.budget + exp.demos_per_iteration if r is None else r for r in reached]
        out["demos_to_target"][arm] = {
            "mean": sum(got) / len(got) if got else None,
            "reached": f"{len(got)}/{len(reached)}",
            "per_seed": reached,
            "mean_censored": sum(censored) / len(censored) if censored else math.nan,
        }
        if arm == RANDOM or RANDOM not in exp.arms:
            continue
        for key, outcome in (
            ("paired_difference", "success"),
            ("paired_difference_false_positive", "false_positive"),
        ):
            diffs, pooled_a, pooled_b = [], [], []
            for s in per_seed:
                a = [o == outcome for o in s["arms"][arm]["final_outcomes"]]
                b = [o == outcome for o in s["arms"][RANDOM]["final_outcomes"]]
                diffs.append(paired_difference(a, b).diff)
                pooled_a += a
                pooled_b += b
            mean, lo, hi = mean_interval(diffs)
            pooled = paired_difference(pooled_a, pooled_b)
            out[key][arm] = {
                "vs": RANDOM,
                "mean": mean,
                "ci95": [lo, hi],
                "per_seed": diffs,
                "pooled_newcombe_ci95": [pooled.low, pooled.high],
            }
    return out
