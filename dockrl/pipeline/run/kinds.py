"""The built-in stage kinds of ``dockrl run`` pipelines.

Each adapter maps a ``[[stage]]`` table's keys onto one stage function of
``dockrl.pipeline`` and returns a small JSON-able summary. Unknown keys are
an error naming the stage and key, so a typo never silently falls back to a
default, and a value of the wrong type (``episodes = "9"``) is one too.
Importing this module registers the kinds with the runner.

Kinds and their keys (defaults in brackets):

- ``teleop-sim``: env [dock-forward], episodes [9], seed [pipeline seed],
  perception [analytic], suboptimal_prob [0.1], max_steps [80]
- ``ingest``: input = a directory of recordings (MCAP, ROS 1 bags, rosbag2
  bag directories) with ``topic_map.toml`` (what ``teleop-sim`` writes) or
  topic_map = PATH; on_error [fail], video_codec [libsvtav1], ros_distro
  [the bag's, else the topic map's, else humble]
- ``discretize``: spec [required: a preset name or a TOML path]
- ``augment``: mirror [false], noise [none; a number or a table {NAME = sigma}],
  copies [1], seed, spec
- ``train``: activation [gaussian], sigma [0.85], trials [300], order
  [cyclic], algorithm [sarsa], seed, exclude_augmented [false]
- ``evaluate``: input = a policy stage; env [dock-forward], episodes [50],
  seed, perception [analytic], greedy [false], plot_episodes [[0]]
- ``refine``: input = a discretized dataset stage; env, iterations [3],
  demos_per_iteration [5], eval_episodes [200], target_success [0.9],
  activation [gaussian], trials [300], arms [["takeover", "random"]],
  takeover_back [3], perception [analytic], seed

The library defaults are read (``pipeline/stages/defaults.default_of``), not
repeated: :data:`KIND_DEFAULTS` gives each kind's keys and defaults; only
``env``, ``episodes`` and ``plot_episodes`` (required arguments of the
library) and ``seed`` (the pipeline's seed) are set here.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from dockrl.errors import ConfigError
from dockrl.io.atomic import rename_into_place
from dockrl.io.table import check_keys
from dockrl.pipeline.run.runner import StageContext, StageKind, register_stage
from dockrl.pipeline.stages.defaults import default_of

Params = dict[str, Any]


#: TOML types a key accepts, by the type of its default (a None default: anything).
_ACCEPTS: dict[type, tuple[type, ...]] = {
    bool: (bool,),
    int: (int,),
    float: (int, float),
    str: (str,),
    list: (list,),
}


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_type(ctx: StageContext, key: str, value: Any, default: Any, number_list: bool) -> None:
    """ConfigError naming the stage and key when ``value`` has not the default's type."""
    accepted = _ACCEPTS.get(type(default))
    if default is None or accepted is None:
        return
    ok = isinstance(value, accepted) and (bool in accepted or not isinstance(value, bool))
    if number_list and isinstance(value, list):
        ok = bool(value) and all(_is_number(v) for v in value)
    if not ok:
        want = " or ".join(a.__name__ for a in accepted) + (" or list of numbers" * number_list)
        msg = f"stage {ctx.name!r}: {key}: expected {want}, got {type(value).__name__} {value!r}"
        raise ConfigError(msg)


def _take(
    ctx: StageContext,
    params: Params,
    allowed: dict[str, Any],
    number_lists: tuple[str, ...] = (),
) -> Params:
    """``allowed`` (key -> default) filled from ``params``; unknown keys are an error.

    A given value must have its default's type (an int where a float is
    expected is fine; ``number_lists`` keys also take a list of numbers).
    """
    check_keys(params, allowed, f"stage {ctx.name!r}", "", ConfigError)
    for key, value in params.items():
        _check_type(ctx, key, value, allowed[key], key in number_lists)
    return {k: params.get(k, v) for k, v in allowed.items()}


def _one_input(ctx: StageContext, inputs: list[Path]) -> Path:
    if len(inputs) != 1:
        msg = f"stage {ctx.name!r}: needs exactly one input, got {len(inputs)}"
        raise ConfigError(msg)
    return inputs[0]


def teleop_keys(seed: int) -> Params:
    """Keys of the ``teleop-sim`` kind and their defaults."""
    from dockrl.pipeline.stages.teleop import TeleopOptions as fn

    keys: Params = {"env": "dock-forward", "episodes": 9, "seed": seed}
    keys.update({k: default_of(fn, k) for k in ("perception", "suboptimal_prob", "max_steps")})
    return keys


def teleop_stage(ctx: StageContext, inputs: list[Path], params: Params, out: Path) -> Params:
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

    p = _take(ctx, params, teleop_keys(ctx.seed))
    ctx.say(f"tele-operating {p['episodes']} {p['env']} demonstrations")
    options = TeleopOptions(
        n_episodes=int(p["episodes"]),
        seed=int(p["seed"]),
        perception=str(p["perception"]),
        suboptimal_prob=float(p["suboptimal_prob"]),
        max_steps=int(p["max_steps"]),
        until_kept=True,
    )
    report = record_demonstrations(p["env"], out, options, progress=ctx.stage_progress)
    return {
        "files": len(report.files),
        "attempts": report.attempts,
        "mean_steps": (sum(report.steps_kept) / len(report.steps_kept))
        if report.steps_kept
        else None,
    }


def ingest_keys(seed: int) -> Params:
    """Keys of the ``ingest`` kind and their defaults (``ros_distro`` "" = the bag's)."""
    from dockrl.pipeline.stages.ingest import IngestOptions as fn

    keys: Params = {"topic_map": None, "ros_distro": ""}
    keys.update({k: default_of(fn, k) for k in ("on_error", "video_codec")})
    return keys


def ingest_stage(ctx: StageContext, inputs: list[Path], params: Params, out: Path) -> Params:
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest

    src = _one_input(ctx, inputs)
    p = _take(ctx, params, ingest_keys(ctx.seed))
    tmap = Path(p["topic_map"]) if p["topic_map"] else src / "topic_map.toml"
    if not tmap.exists():
        msg = f"stage {ctx.name!r}: topic_map: {tmap} does not exist"
        raise ConfigError(msg)
    ctx.say(f"ingesting {src}")
    result = ingest(
        [src],
        tmap,
        out,
        IngestOptions(
            workers=ctx.workers,
            on_error=str(p["on_error"]),
            report_path=out.parent / "ingest-report.json",
            video_codec=str(p["video_codec"]),
            executor=ctx.executor_name,
            address=ctx.address,
            ros_distro=str(p["ros_distro"]) or None,
        ),
        progress=ctx.stage_progress,
    )
    # keep the report beside the dataset, inside the stage output
    rename_into_place(result.report_path, out / "meta" / "ingest-report.json")
    totals = result.report.get("summary", {})
    return {k: totals.get(k) for k in ("episodes", "frames", "dropped", "files_skipped")}


def discretize_stage(ctx: StageContext, inputs: list[Path], params: Params, out: Path) -> Params:
    from dockrl.pipeline.stages.discretize import discretize_dataset

    p = _take(ctx, params, KIND_DEFAULTS["discretize"](ctx.seed))
    if not p["spec"]:
        msg = f"stage {ctx.name!r}: spec: required (a preset name or a TOML path)"
        raise ConfigError(msg)
    ctx.say(f"discretizing with {p['spec']}")
    res = discretize_dataset(
        _one_input(ctx, inputs),
        out,
        str(p["spec"]),
        coverage=False,
        progress=ctx.stage_progress,
    )
    return {"episodes": res.n_episodes, "frames": res.n_frames, "dropped": res.dropped_frames}


def augment_keys(seed: int) -> Params:
    """Keys of the ``augment`` kind and their defaults."""
    from dockrl.pipeline.stages.augment import augment_dataset as fn

    keys: Params = {k: default_of(fn, k) for k in ("mirror", "noise", "copies", "spec")}
    keys["seed"] = seed
    return keys


def augment_stage(ctx: StageContext, inputs: list[Path], params: Params, out: Path) -> Params:
    from dockrl.pipeline.stages.augment import augment_dataset

    p = _take(ctx, params, augment_keys(ctx.seed))
    res = augment_dataset(
        _one_input(ctx, inputs),
        out,
        spec=p["spec"],
        mirror=bool(p["mirror"]),
        noise=p["noise"],
        copies=int(p["copies"]),
        seed=int(p["seed"]),
        progress=ctx.stage_progress,
    )
    return {k: v for k, v in vars(res).items() if isinstance(v, int | float | str)}


def train_keys(seed: int) -> Params:
    """Keys of the ``train`` kind and their defaults (``TrainConfig``'s)."""
    from dockrl.pipeline.stages.train import TrainConfig

    names = ("activation", "sigma", "trials", "order", "algorithm", "exclude_augmented")
    keys: Params = {k: default_of(TrainConfig, k) for k in names}
    keys["seed"] = seed
    return keys


def train_stage(ctx: StageContext, inputs: list[Path], params: Params, out: Path) -> Params:
    from dockrl.pipeline.stages.train import TrainConfig, train_policy

    p = _take(ctx, params, train_keys(ctx.seed), number_lists=("sigma",))
    sigma = p["sigma"]
    cfg = TrainConfig(
        algorithm=str(p["algorithm"]),
        activation=str(p["activation"]),
        sigma=tuple(float(s) for s in sigma) if isinstance(sigma, list) else float(sigma),
        trials=int(p["trials"]),
        order=str(p["order"]),
        seed=int(p["seed"]),
        exclude_augmented=bool(p["exclude_augmented"]),
    )
    ctx.say(f"training {cfg.activation} for {cfg.trials} trials")
    res = train_policy(_one_input(ctx, inputs), out, cfg, progress=ctx.stage_progress)
    return {"episodes": res.episodes, "frames": res.frames, "activation": cfg.activation}


def evaluate_keys(seed: int) -> Params:
    """Keys of the ``evaluate`` kind and their defaults."""
    from dockrl.pipeline.stages.evaluate import EvaluateOptions as fn

    return {
        "env": "dock-forward",
        "episodes": 50,
        "seed": seed,
        "perception": default_of(fn, "perception"),
        "greedy": False,  # evaluate's greedy=None: keep ``selection``
        "plot_episodes": [0],
    }


def evaluate_stage(ctx: StageContext, inputs: list[Path], params: Params, out: Path) -> Params:
    from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate

    p = _take(ctx, params, evaluate_keys(ctx.seed))
    ctx.say(f"evaluating {p['episodes']} episodes on {p['env']}")
    res = evaluate(
        _one_input(ctx, inputs),
        str(p["env"]),
        EvaluateOptions(
            episodes=int(p["episodes"]),
            seed=int(p["seed"]),
            workers=ctx.workers,
            perception=str(p["perception"]),
            plot_episodes=list(p["plot_episodes"]),
            out_dir=out,
            json_path=out / "evaluation.json",
            greedy=bool(p["greedy"]),
            executor=ctx.executor_name,
            address=ctx.address,
        ),
        progress=ctx.stage_progress,
    )
    keys = ("episodes", "success", "false_positive", "aborted", "mean_steps_success")
    return {k: res.summary.get(k) for k in keys}


def refine_keys(seed: int) -> Params:
    """Keys of the ``refine`` kind and their defaults (``RefineConfig``'s, ``RefineOptions``')."""
    from dockrl.pipeline.refine.loop import RefineConfig
    from dockrl.pipeline.refine.options import RefineOptions

    names = ("iterations", "demos_per_iteration", "eval_episodes", "target_success")
    keys: Params = {"env": "dock-forward"}
    keys.update({k: default_of(RefineConfig, k) for k in names})
    keys.update({k: default_of(RefineOptions, k) for k in ("activation", "trials")})
    keys["arms"] = list(default_of(RefineConfig, "arms"))
    keys["takeover_back"] = default_of(RefineConfig, "takeover_back")
    keys["perception"] = default_of(RefineOptions, "perception")
    keys["seed"] = seed
    return keys


def refine_stage(ctx: StageContext, inputs: list[Path], params: Params, out: Path) -> Params:
    from dockrl.pipeline.refine.docking_run import run_refine
    from dockrl.pipeline.refine.loop import RefineConfig
    from dockrl.pipeline.refine.options import RefineOptions

    p = _take(ctx, params, refine_keys(ctx.seed))
    cfg = RefineConfig(
        iterations=int(p["iterations"]),
        demos_per_iteration=int(p["demos_per_iteration"]),
        eval_episodes=int(p["eval_episodes"]),
        target_success=float(p["target_success"]),
        seed=int(p["seed"]),
        arms=tuple(str(a) for a in p["arms"]),
        takeover_back=int(p["takeover_back"]),
    )
    options = RefineOptions(
        env=str(p["env"]),
        repo=ctx.repo,
        activation=str(p["activation"]),
        perception=str(p["perception"]),
        workers=ctx.workers,
        trials=int(p["trials"]),
        tag_prefix=f"{ctx.name}-",
        executor=ctx.executor_name,
        address=ctx.address,
    )
    result, paths = run_refine(
        _one_input(ctx, inputs), out, cfg, options, hub=ctx.hub_root, progress=ctx.stage_progress
    )
    # relative to the stage output: the stage runs in a temporary directory renamed after
    final = {arm: result.arm_rows(arm)[-1]["revision"] for arm in result.arms}
    return {
        "status": result.status,
        "stop_reason": result.stop_reason,
        "report": paths.html.name,
        # each arm's last dataset revision (org/name@id), read by the demo
        "final_revision": {a: r for a, r in final.items() if r is not None},
    }


#: kind -> (pipeline seed -> its keys and defaults)
KIND_DEFAULTS: dict[str, Callable[[int], Params]] = {
    "teleop-sim": teleop_keys,
    "ingest": ingest_keys,
    "discretize": lambda seed: {"spec": None},
    "augment": augment_keys,
    "train": train_keys,
    "evaluate": evaluate_keys,
    "refine": refine_keys,
}

_KINDS: dict[str, tuple[Callable[..., Params], bool, str]] = {
    "teleop-sim": (teleop_stage, False, "Simulated tele-operation -> MCAP files + topic map."),
    "ingest": (ingest_stage, True, "Recordings (MCAP, ROS bags) -> LeRobot v3.0 dataset."),
    "discretize": (discretize_stage, True, "Add discrete state/action columns."),
    "augment": (augment_stage, True, "Mirror / noise augmentation."),
    "train": (train_stage, False, "Supervised SARSA -> policy directory."),
    "evaluate": (evaluate_stage, False, "Policy in simulation -> evaluation.json + plots."),
    "refine": (refine_stage, False, "Refinement loop -> report.{md,html,json}."),
}

for _name, (_fn, _dataset, _help) in _KINDS.items():
    register_stage(_name, StageKind(fn=_fn, dataset=_dataset, help=_help))
