"""``dockrl demo``: the whole pipeline on the built-in simulator.

Simulated tele-operation of forward docking (camera rendered by pybullet,
landmarks detected with OpenCV ArUco) → MCAP files → ingest → discretize
(preset ``dock-forward``) → train single and Gaussian → evaluate both → one
refinement iteration (take-over arm -- the operator takes over failed
episodes where the policy went wrong -- against the random-start control
arm, on the same held-out evaluation starts) → the report. It is an
ordinary ``dockrl run`` pipeline, written to ``DIR/pipeline.toml``, so a
second ``dockrl demo`` (or ``dockrl run DIR/pipeline.toml``) re-uses every
finished stage.

Outputs: ``DIR/dataset`` (the final revision as a plain LeRobot v3.0 root),
``DIR/report.{html,md,json}``, the hub at ``DIR/hub`` and every stage's
output under ``DIR/run``.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dockrl.errors import PipelineError
from dockrl.pipeline.run.runner import Runner, StageOutcome, load_pipeline
from dockrl.progress import Progress
from dockrl.training.hyperparameters import TRIALS

REPO = "demo/dock-forward"


@dataclass(frozen=True)
class DemoSettings:
    """Sizes of a demo run; ``quick`` trades statistical power for time."""

    demos: int = 9  # the paper's forward protocol: 9 demonstrations
    trials: int = TRIALS
    eval_episodes: int = 100
    refine_eval_episodes: int = 40
    demos_per_iteration: int = 6
    teleop_perception: str = "rendered"
    eval_perception: str = "analytic"

    @classmethod
    def quick(cls) -> DemoSettings:
        return cls(
            demos=6,
            trials=100,
            eval_episodes=20,
            refine_eval_episodes=10,
            demos_per_iteration=3,
        )


def pipeline_toml(s: DemoSettings, *, workers: int, executor: str, seed: int) -> str:
    """The demo as a ``dockrl run`` pipeline file."""
    ev = f'env = "dock-forward"\nepisodes = {s.eval_episodes}\nperception = "{s.eval_perception}"'
    return f"""# Written by `dockrl demo`; re-run with `dockrl run pipeline.toml`.
[pipeline]
name = "dockrl-demo"
workdir = "run"
hub = "hub"
repo = "{REPO}"
executor = "{executor}"
workers = {workers}
seed = {seed}

[[stage]]
name = "recordings"
kind = "teleop-sim"
env = "dock-forward"
episodes = {s.demos}
perception = "{s.teleop_perception}"

[[stage]]
name = "ingested"
kind = "ingest"

[[stage]]
name = "discretized"
kind = "discretize"
spec = "dock-forward"

[[stage]]
name = "policy-single"
kind = "train"
activation = "single"
trials = {s.trials}

[[stage]]
name = "policy-gaussian"
kind = "train"
input = "discretized"
activation = "gaussian"
trials = {s.trials}

[[stage]]
name = "eval-single"
kind = "evaluate"
input = "policy-single"
{ev}

[[stage]]
name = "eval-gaussian"
kind = "evaluate"
input = "policy-gaussian"
{ev}

[[stage]]
name = "refine"
kind = "refine"
input = "discretized"
env = "dock-forward"
iterations = 1
arms = ["takeover", "random"]
demos_per_iteration = {s.demos_per_iteration}
eval_episodes = {s.refine_eval_episodes}
trials = {s.trials}
perception = "{s.eval_perception}"
"""


@dataclass(frozen=True)
class DemoResult:
    out: Path
    dataset: Path
    report_html: Path
    report_json: Path
    outcomes: list[StageOutcome]
    viewer: Path | None = None


def run_demo(
    out: Path,
    *,
    quick: bool = False,
    workers: int = 1,
    executor: str = "local",
    seed: int = 0,
    force: tuple[str, ...] = (),
    settings: DemoSettings | None = None,
    on_event: Callable[[str, StageOutcome], None] | None = None,
    progress: Progress | None = None,
) -> DemoResult:
    """Run the demo pipeline into ``out`` and assemble dataset and report."""
    from dockrl.pipeline.run import kinds

    del kinds  # registers the stage kinds
    if settings is None:
        settings = DemoSettings.quick() if quick else DemoSettings()
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    toml_path = out / "pipeline.toml"
    toml_path.write_text(pipeline_toml(settings, workers=workers, executor=executor, seed=seed))
    spec = load_pipeline(toml_path)
    outcomes = Runner(spec, force=force, on_event=on_event, progress=progress).run()
    by_name = {o.name: o for o in outcomes}
    dataset = _final_dataset(spec.hub, by_name["refine"], out / "dataset")
    from dockrl.experiments.demo_report import write_demo_report
    from dockrl.viewer import write_viewer

    viewer = write_viewer(dataset, out / "viewer").index_html
    paths = write_demo_report(out, by_name, settings=_settings_dict(settings, quick), viewer=viewer)
    return DemoResult(out, dataset, paths.html, paths.json, outcomes, viewer)


def _settings_dict(s: DemoSettings, quick: bool) -> dict[str, Any]:
    d = dict(vars(s))
    d["quick"] = quick
    return d


def _final_dataset(hub_root: Path | None, refine: StageOutcome, dest: Path) -> Path:
    """Check out the take-over arm's last revision (from the runner's state: the refine
    stage's summary) as a plain LeRobot root."""
    from dockrl.datasets.hub.store import Hub

    final = refine.summary.get("final_revision") or {}
    rev = final.get("takeover") or next(iter(final.values()), None)
    if not isinstance(rev, str):
        msg = f"{refine.output}: stage refine: no final dataset revision in its summary"
        raise PipelineError(msg)
    if dest.exists():
        shutil.rmtree(dest)
    Hub(hub_root).checkout(rev, dest)
    return dest
