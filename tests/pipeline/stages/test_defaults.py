"""One place for defaults: CLI option default == TOML stage-kind default == library default."""

from __future__ import annotations

import importlib
from typing import Any

import click
import pytest

from dockrl.commands.parsing import parse_sigma
from dockrl.pipeline.refine.loop import RefineConfig
from dockrl.pipeline.refine.options import RefineOptions
from dockrl.pipeline.run import kinds
from dockrl.pipeline.stages.augment import augment_dataset
from dockrl.pipeline.stages.defaults import default_of
from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate
from dockrl.pipeline.stages.ingest import IngestOptions
from dockrl.pipeline.stages.teleop import TeleopOptions
from dockrl.pipeline.stages.train import TrainConfig


def _cli_default(command: str, option: str) -> Any:
    cmd = importlib.import_module(f"dockrl.commands.{command}").command
    param = next(p for p in cmd.params if p.name == option)
    assert isinstance(param, click.Option)
    if param.is_flag and not isinstance(param.default, bool):
        return False
    return param.default


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _arms(text: str) -> list[str]:
    return text.split(",")


#: (kind, TOML key, CLI command, CLI option, library source, library name, CLI value -> library)
SHARED: list[tuple[str, str, str, str, Any, str, Any]] = [
    ("teleop-sim", "perception", "teleop", "perception", TeleopOptions, "perception", None),
    ("teleop-sim", "suboptimal_prob", "teleop", "operator_noise", TeleopOptions,
     "suboptimal_prob", None),
    ("teleop-sim", "max_steps", "teleop", "max_steps", TeleopOptions, "max_steps", None),
    ("ingest", "on_error", "ingest", "on_error", IngestOptions, "on_error", None),
    ("ingest", "video_codec", "ingest", "video_codec", IngestOptions, "video_codec", None),
    ("augment", "copies", "augment", "copies", augment_dataset, "copies", None),
    ("augment", "mirror", "augment", "mirror", augment_dataset, "mirror", None),
    ("augment", "noise", "augment", "noise", augment_dataset, "noise", None),
    ("train", "activation", "train", "activation", TrainConfig, "activation", None),
    ("train", "algorithm", "train", "algorithm", TrainConfig, "algorithm", None),
    ("train", "trials", "train", "trials", TrainConfig, "trials", None),
    ("train", "order", "train", "order", TrainConfig, "order", None),
    ("train", "sigma", "train", "sigma", TrainConfig, "sigma", parse_sigma),
    ("train", "exclude_augmented", "train", "exclude_augmented", TrainConfig,
     "exclude_augmented", None),
    ("evaluate", "perception", "evaluate", "perception", EvaluateOptions, "perception",
     None),
    ("refine", "iterations", "refine", "iterations", RefineConfig, "iterations", None),
    ("refine", "demos_per_iteration", "refine", "demos_per_iteration", RefineConfig,
     "demos_per_iteration", None),
    ("refine", "eval_episodes", "refine", "eval_episodes", RefineConfig, "eval_episodes", None),
    ("refine", "target_success", "refine", "target_success", RefineConfig, "target_success",
     None),
    ("refine", "takeover_back", "refine", "takeover_back", RefineConfig, "takeover_back", None),
    ("refine", "arms", "refine", "arms", RefineConfig, "arms", _arms),
    ("refine", "activation", "refine", "activation", RefineOptions, "activation", None),
    ("refine", "trials", "refine", "trials", RefineOptions, "trials", None),
    ("refine", "perception", "refine", "perception", RefineOptions, "perception", None),
]  # fmt: skip


@pytest.mark.parametrize(
    ("kind", "key", "command", "option", "source", "name", "convert"),
    SHARED,
    ids=[f"{s[0]}.{s[1]}" for s in SHARED],
)
def test_cli_toml_and_library_defaults_agree(
    kind: str, key: str, command: str, option: str, source: Any, name: str, convert: Any
) -> None:
    library = default_of(source, name)
    toml = kinds.KIND_DEFAULTS[kind](0)[key]
    cli = _cli_default(command, option)
    if convert is not None:
        cli = convert(cli)
    assert _plain(toml) == _plain(library) == _plain(cli)


def test_refine_iterations_is_three_everywhere() -> None:
    # the README/docs budget; kinds.py once said 1 and RefineConfig/the CLI 3
    assert kinds.KIND_DEFAULTS["refine"](0)["iterations"] == 3 == RefineConfig().iterations
    assert _cli_default("refine", "iterations") == 3


def test_every_kind_key_with_a_library_default_is_listed() -> None:
    # keys a kind sets itself: required library arguments, the pipeline seed, ...
    own = {"env", "episodes", "seed", "plot_episodes", "greedy", "topic_map", "ros_distro", "spec"}
    listed = {(s[0], s[1]) for s in SHARED}
    for kind, keys in kinds.KIND_DEFAULTS.items():
        for key in keys(0):
            assert key in own or (kind, key) in listed, (kind, key)


def test_default_of_names_the_missing_key() -> None:
    with pytest.raises(KeyError, match="TrainConfig: no field 'nope'"):
        default_of(TrainConfig, "nope")
    with pytest.raises(KeyError, match="evaluate: no parameter 'policy' with a default"):
        default_of(evaluate, "policy")
