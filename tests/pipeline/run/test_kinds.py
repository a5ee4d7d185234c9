from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.errors import ConfigError
from dockrl.pipeline.run import kinds
from dockrl.pipeline.run.runner import STAGE_KINDS, StageContext


def _ctx() -> StageContext:
    return StageContext(name="s", workdir=Path("."))


def test_builtin_kinds_are_registered():
    assert {"teleop-sim", "ingest", "discretize", "augment", "train", "evaluate", "refine"} <= set(
        STAGE_KINDS
    )
    assert STAGE_KINDS["ingest"].dataset and not STAGE_KINDS["train"].dataset


def test_unknown_stage_key_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"stage 's': trails: unknown key \(allowed: \['"):
        kinds.train_stage(_ctx(), [tmp_path], {"trails": 3}, tmp_path / "out")


def test_discretize_needs_a_spec(tmp_path):
    with pytest.raises(ConfigError, match="spec: required"):
        kinds.discretize_stage(_ctx(), [tmp_path], {}, tmp_path / "out")


def test_ingest_needs_a_topic_map(tmp_path):
    with pytest.raises(ConfigError, match=r"topic_map: .* does not exist"):
        kinds.ingest_stage(_ctx(), [tmp_path], {}, tmp_path / "out")


def test_single_input_stages_reject_two_inputs(tmp_path):
    with pytest.raises(ConfigError, match="needs exactly one input, got 2"):
        kinds.discretize_stage(_ctx(), [tmp_path, tmp_path], {"spec": "x"}, tmp_path / "o")


@pytest.mark.parametrize(
    ("fn", "params", "match"),
    [
        (kinds.teleop_stage, {"episodes": "a"}, r"stage 's': episodes: expected int, got str 'a'"),
        (kinds.teleop_stage, {"episodes": True}, r"episodes: expected int, got bool True"),
        (kinds.teleop_stage, {"suboptimal_prob": "x"}, r"suboptimal_prob: expected int or float"),
        (kinds.evaluate_stage, {"greedy": 1}, r"greedy: expected bool, got int 1"),
        (kinds.evaluate_stage, {"plot_episodes": 0}, r"plot_episodes: expected list, got int"),
        (kinds.train_stage, {"sigma": "wide"}, r"sigma: expected int or float or list of numbers"),
        (kinds.train_stage, {"sigma": [0.5, "x"]}, r"sigma: expected .*, got list \[0\.5, 'x'\]"),
        (kinds.refine_stage, {"env": 3}, r"env: expected str, got int 3"),
    ],
)
def test_mistyped_stage_keys_are_named(tmp_path, fn, params, match):
    with pytest.raises(ConfigError, match=match):
        fn(_ctx(), [tmp_path], params, tmp_path / "out")


def test_well_typed_values_pass_the_check():
    ctx = _ctx()
    allowed = {"sigma": 0.85, "trials": 300, "spec": None}
    p = kinds._take(ctx, {"sigma": [1, 0.5], "trials": 3, "spec": 2}, allowed, ("sigma",))
    assert p == {"sigma": [1, 0.5], "trials": 3, "spec": 2}
    assert kinds._take(ctx, {"sigma": 1}, allowed)["sigma"] == 1  # an int is a float


def test_ingest_stage_reads_a_bag_directory(tmp_path):
    from dockrl.datasets.lerobot.reader import DatasetReader
    from tests.ros_builders import TURTLE_MAP, turtle_messages, write_rosbag2

    bag = write_rosbag2(tmp_path / "bag", turtle_messages(2.0))
    (tmp_path / "m.toml").write_text(TURTLE_MAP)
    params = {"topic_map": str(tmp_path / "m.toml"), "ros_distro": "jazzy"}
    out = tmp_path / "out"
    summary = kinds.ingest_stage(_ctx(), [bag], params, out)
    assert summary["frames"] == 10 and summary["episodes"] == 1
    assert DatasetReader(out).info.features["action"].names == ["linear.x", "angular.z"]
    with pytest.raises(ConfigError, match=r"ros_distro: expected str, got int 3"):
        kinds.ingest_stage(_ctx(), [bag], {**params, "ros_distro": 3}, tmp_path / "o2")
