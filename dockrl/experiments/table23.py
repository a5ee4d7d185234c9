"""The paper's Tables 2 and 3 (docking), measured through the real pipeline.

Protocol (Section 5): tele-operated demonstrations (here the simulated
operator, recorded as MCAP exactly as on the robot) -> ``ingest`` ->
``discretize`` with the task's preset -> ``train`` supervised SARSA twice
(single and Gaussian state activation, 300 off-line trials, demonstrations
presented cyclically) -> ``evaluate`` both policies on the same test trials
(same seeds, hence the same start poses).

* Table 2, backward docking: 50 demonstrations (paper: about 20 steps
  each), each presented 6 times, 10 test trials.
* Table 3, forward docking: 9 demonstrations (paper: about 12 steps),
  300 repetitions, 25 test trials.

>>> PROTOCOLS["table2"].demos, PROTOCOLS["table3"].test_trials
(50, 25)
"""

from __future__ import annotations

import math
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.errors import PipelineError
from dockrl.training.hyperparameters import TRIALS

ARMS = ("single", "gaussian")


@dataclass(frozen=True)
class DockingProtocol:
    """One table's protocol and the paper's numbers."""

    table: str
    env: str
    preset: str
    demos: int
    trials: int
    test_trials: int
    paper_demo_steps: float
    #: arm -> success, false_positive, aborted, mean_steps_success, std_steps_success
    paper: dict[str, dict[str, float]] = field(default_factory=dict)


PROTOCOLS: dict[str, DockingProtocol] = {
    "table2": DockingProtocol(
        "table2",
        "dock-backward",
        "dock-backward",
        demos=50,
        trials=TRIALS,
        test_trials=10,
        paper_demo_steps=20.0,
        paper={
            "single": {
                "success": 6,
                "false_positive": 1,
                "aborted": 3,
                "mean_steps_success": 23.80,
                "std_steps_success": 8.23,
            },
            "gaussian": {
                "success": 8,
                "false_positive": 1,
                "aborted": 1,
                "mean_steps_success": 19.30,
                "std_steps_success": 8.35,
            },
        },
    ),
    "table3": DockingProtocol(
        "table3",
        "dock-forward",
        "dock-forward",
        demos=9,
        trials=TRIALS,
        test_trials=25,
        paper_demo_steps=12.0,
        paper={
            "single": {
                "success": 13,
                "false_positive": 0,
                "aborted": 12,
                "mean_steps_success": 71.08,
                "std_steps_success": 59.08,
            },
            "gaussian": {
                "success": 23,
                "false_positive": 0,
                "aborted": 2,
                "mean_steps_success": 13.70,
                "std_steps_success": 11.19,
            },
        },
    ),
}


@dataclass
class TableResult:
    """Measured arms beside the paper's, and where the artifacts went."""

    protocol: DockingProtocol
    test_trials: int
    seed: int
    demos: dict[str, Any]
    arms: dict[str, dict[str, Any]]
    workdir: Path | None
    perception: str = "analytic"
    action_selection: str = "greedy-random"

    def to_dict(self) -> dict[str, Any]:
        """The ``--json`` document: ``single`` and ``gaussian`` with the evaluate keys."""
        proto = asdict(self.protocol)
        paper = proto.pop("paper")
        return {
            "table": self.protocol.table,
            "env": self.protocol.env,
            "protocol": {
                **proto,
                "test_trials": self.test_trials,
                "seed": self.seed,
                "perception": self.perception,
                "action_selection": self.action_selection,
            },
            "demos": self.demos,
            "single": self.arms["single"],
            "gaussian": self.arms["gaussian"],
            "paper": paper,
            # the JSON key keeps its spelling (file format); the attribute is ``workdir``
            "work_dir": str(self.workdir) if self.workdir is not None else None,
        }


def _fmt_steps(mean: float | None, std: float | None) -> str:
    if mean is None or not math.isfinite(mean):
        return "n/a"
    return f"{mean:.2f} ± {std if std is not None and math.isfinite(std) else 0.0:.2f}"


def format_table(result: TableResult) -> list[str]:
    """The measured table printed beside the paper's (one row per arm and source)."""
    p = result.protocol
    title = "Table 2 (backward docking)" if p.table == "table2" else "Table 3 (forward docking)"
    head = f"{'':<22}{'success':>9}{'false pos.':>12}{'aborted':>9}   steps on success (±STD)"
    lines = [title, head]
    for arm in ARMS:
        ref = p.paper[arm]
        n_ref = int(ref["success"] + ref["false_positive"] + ref["aborted"])
        lines.append(
            f"{'paper ' + arm:<22}{int(ref['success']):>6}/{n_ref:<2}"
            f"{int(ref['false_positive']):>9}/{n_ref:<2}{int(ref['aborted']):>6}/{n_ref:<2}"
            f"   {_fmt_steps(ref['mean_steps_success'], ref['std_steps_success'])}"
        )
        s = result.arms[arm]
        n = s["episodes"]
        lo, hi = s["success_ci"]
        lines.append(
            f"{'dockrl ' + arm:<22}{s['success']:>6}/{n:<2}"
            f"{s['false_positive']:>9}/{n:<2}{s['aborted']:>6}/{n:<2}"
            f"   {_fmt_steps(s['mean_steps_success'], s['std_steps_success'])}"
            f"   (success 95% CI {100 * lo:.0f}-{100 * hi:.0f}%)"
        )
    d = result.demos
    lines.append(
        f"demonstrations: {d['kept']} kept of {d['attempts']} ({d['discarded']} discarded), "
        f"mean {d['mean_steps_kept']:.1f} steps (paper: {p.demos} of about "
        f"{p.paper_demo_steps:.0f}); {p.trials} off-line trials; "
        f"{result.test_trials} test trials, {result.action_selection} actions"
    )
    return lines


Stage = Callable[[str], None]


def reproduce_docking(
    table: str,
    *,
    test_trials: int | None = None,
    seed: int = 0,
    perception: str = "analytic",
    workers: int = 1,
    workdir: str | Path | None = None,
    selection: str = "greedy-random",
    demos: int | None = None,
    operator_noise: float = 0.1,
    stage: Stage | None = None,
) -> TableResult:
    """Run a table's protocol end to end; see the module docstring.

    ``workdir`` keeps every artifact (MCAP, datasets, policies, evaluation
    outputs); without it a temporary directory is used and removed.
    ``demos`` overrides the number of demonstrations (tests, studies);
    ``operator_noise`` is the operator's suboptimal-key probability.
    """
    proto = PROTOCOLS.get(table)
    if proto is None:
        msg = f"reproduce: table: unknown table {table!r} (known: {', '.join(PROTOCOLS)})"
        raise PipelineError(msg)
    n_test = proto.test_trials if test_trials is None else test_trials
    if n_test < 1:
        msg = f"reproduce {table}: test_trials: must be >= 1, got {n_test}"
        raise PipelineError(msg)
    n_demos = proto.demos if demos is None else demos
    if n_demos < 1:
        msg = f"reproduce {table}: demos: must be >= 1, got {n_demos}"
        raise PipelineError(msg)
    temp = workdir is None
    root = Path(tempfile.mkdtemp(prefix=f"dockrl-{table}-")) if temp else Path(workdir)  # type: ignore[arg-type]
    try:
        result = _run(
            proto, root, n_test, n_demos, seed, perception, workers, selection, stage, not temp,
            operator_noise,
        )  # fmt: skip
    finally:
        if temp:
            shutil.rmtree(root, ignore_errors=True)
    result.workdir = None if temp else root
    return result


def _run(
    proto: DockingProtocol,
    root: Path,
    n_test: int,
    n_demos: int,
    seed: int,
    perception: str,
    workers: int,
    selection: str,
    stage: Stage | None,
    keep: bool,
    operator_noise: float,
) -> TableResult:
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
    from dockrl.pipeline.stages.train import TrainConfig, fit_policy, load_training_data

    def say(text: str) -> None:
        if stage is not None:
            stage(text)

    teleop_seed, train_seed, test_seed = (
        int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(3)
    )
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        msg = f"{root}: cannot create work directory: {err.strerror}"
        raise PipelineError(msg) from err
    say(f"tele-operating {n_demos} demonstrations ({proto.env})")
    options = TeleopOptions(
        n_episodes=n_demos, seed=teleop_seed, perception=perception, until_kept=True,
        overwrite=True, suboptimal_prob=operator_noise,
    )  # fmt: skip
    rep = record_demonstrations(proto.env, root / "mcap", options)
    if rep.kept == 0:
        msg = f"reproduce {proto.table}: no successful demonstration in {rep.attempts} attempts"
        raise PipelineError(msg)
    say("ingest MCAP -> LeRobot v3.0")
    ingest([root / "mcap"], rep.topic_map, root / "raw", IngestOptions(overwrite=True))
    say(f"discretize (preset {proto.preset})")
    discretize_dataset(
        root / "raw", root / "discrete", proto.preset, overwrite=True, coverage=False
    )
    data = load_training_data(root / "discrete")
    arms: dict[str, dict[str, Any]] = {}
    for arm in ARMS:
        say(f"train supervised SARSA, {arm} activation, {proto.trials} trials")
        cfg = TrainConfig(activation=arm, trials=proto.trials, seed=train_seed)
        fit_policy(data, cfg).save(root / f"policy-{arm}", overwrite=True)
        say(f"evaluate {arm} on {n_test} test trials")
        eval_options = EvaluateOptions(
            episodes=n_test, seed=test_seed, workers=workers, perception=perception,
            out_dir=root / f"eval-{arm}", selection=selection,
            plot_episodes=[0] if keep else [], overwrite=True,
        )  # fmt: skip
        out = evaluate(root / f"policy-{arm}", proto.env, eval_options)
        arms[arm] = out.summary
    demo_summary = {k: v for k, v in rep.to_dict().items() if k not in ("episodes", "files")}
    return TableResult(
        proto,
        n_test,
        seed,
        demo_summary,
        arms,
        root,
        perception=perception,
        action_selection=selection,
    )
