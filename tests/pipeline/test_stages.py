from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.errors import ConfigError
from dockrl.pipeline import stages
from dockrl.pipeline.runner import STAGE_KINDS, StageContext


def _ctx() -> StageContext:
    return StageContext(name="s", workdir=Path("."))


def test_builtin_kinds_are_registered():
    assert {"teleop-sim", "ingest", "discretize", "augment", "train", "evaluate", "refine"} <= set(
        STAGE_KINDS
    )
    assert STAGE_KINDS["ingest"].dataset and not STAGE_KINDS["train"].dataset


def test_unknown_stage_key_is_named(tmp_path):
    with pytest.raises(ConfigError, match="stage 's': unknown key\\(s\\) trails"):
        stages.train_stage(_ctx(), [tmp_path], {"trails": 3}, tmp_path / "out")


def test_discretize_needs_a_spec(tmp_path):
    with pytest.raises(ConfigError, match="spec: required"):
        stages.discretize_stage(_ctx(), [tmp_path], {}, tmp_path / "out")


def test_ingest_needs_a_topic_map(tmp_path):
    with pytest.raises(ConfigError, match=r"topic_map: .* does not exist"):
        stages.ingest_stage(_ctx(), [tmp_path], {}, tmp_path / "out")


def test_single_input_stages_reject_two_inputs(tmp_path):
    with pytest.raises(ConfigError, match="needs exactly one input, got 2"):
        stages.discretize_stage(_ctx(), [tmp_path, tmp_path], {"spec": "x"}, tmp_path / "o")
