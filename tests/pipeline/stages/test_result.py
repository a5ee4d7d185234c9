"""Every stage result answers the StageResult contract: ``output`` and ``summary``."""

from __future__ import annotations

import dataclasses
import inspect
import json
from pathlib import Path

import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.pipeline.stages.augment import AugmentResult, augment_dataset
from dockrl.pipeline.stages.coverage import CoverageReport, coverage_report
from dockrl.pipeline.stages.discretize import DiscretizeResult, discretize_dataset
from dockrl.pipeline.stages.evaluate import EvaluateOptions, EvaluateOutput, evaluate
from dockrl.pipeline.stages.ingest import IngestOptions, IngestResult, ingest
from dockrl.pipeline.stages.result import StageResult
from dockrl.pipeline.stages.teleop import TeleopOptions, TeleopReport, record_demonstrations
from dockrl.pipeline.stages.train import TrainConfig, TrainResult, train_policy

RESULTS = (
    TeleopReport,
    IngestResult,
    DiscretizeResult,
    AugmentResult,
    TrainResult,
    EvaluateOutput,
    CoverageReport,
)
#: The names ``output`` replaced; none may come back as an alias.
OLD_NAMES = ("dataset", "out", "out_dir")


def _kind(cls: type, name: str) -> str | None:
    """How `cls` has `name`: "field", "property", "other" (another attribute) or None."""
    if name in {f.name for f in dataclasses.fields(cls)}:
        return "field"
    try:
        attr = inspect.getattr_static(cls, name)
    except AttributeError:
        return None
    return "property" if isinstance(attr, property) else "other"


@pytest.mark.parametrize("cls", RESULTS, ids=lambda c: c.__name__)
def test_output_is_a_field_and_no_old_name_remains(cls: type) -> None:
    assert _kind(cls, "output") == "field"
    assert _kind(cls, "summary") in ("field", "property")
    assert [n for n in OLD_NAMES if _kind(cls, n) is not None] == []


def test_every_stage_returns_output_and_summary(tmp_path: Path) -> None:
    rec = record_demonstrations(
        "dock-forward", tmp_path / "rec", TeleopOptions(n_episodes=2, seed=1, until_kept=True)
    )
    raw = ingest([rec.output], rec.topic_map, tmp_path / "raw", IngestOptions(workers=0))
    disc = discretize_dataset(raw.output, tmp_path / "disc", "dock-forward", coverage=False)
    aug = augment_dataset(disc.output, tmp_path / "aug", mirror=True)
    pol = train_policy(aug.output, tmp_path / "pol", TrainConfig(trials=3, seed=0))
    ev = evaluate(
        pol.output, "dock-forward", EvaluateOptions(episodes=2, seed=0, out_dir=tmp_path / "ev")
    )
    cov = coverage_report(aug.output, tmp_path / "cov")
    results = (rec, raw, disc, aug, pol, ev, cov)
    assert all(isinstance(r, StageResult) for r in results)
    assert [type(r) for r in results] == list(RESULTS)
    assert [(type(r).__name__, n) for r in results for n in OLD_NAMES if hasattr(r, n)] == []
    names = ("rec", "raw", "disc", "aug", "pol", "ev", "cov")
    assert [r.output for r in results] == [tmp_path / n for n in names]
    for r in results:
        json.dumps(r.summary)  # JSON-able
    assert rec.summary["kept"] == 2 == len(list((tmp_path / "rec").glob("*.mcap")))
    frames = DatasetReader(tmp_path / "raw").num_frames
    assert raw.summary["episodes"] == 2 and raw.summary["frames"] == frames
    assert disc.summary["frames"] == DatasetReader(tmp_path / "disc").num_frames
    assert aug.summary["episodes"] == 4 == DatasetReader(tmp_path / "aug").num_episodes
    assert aug.summary["augmented"] == 2 and aug.summary["transforms"]["mirror"] == 2
    assert pol.summary["episodes"] == 4 and pol.summary["frames"] == aug.summary["frames"]
    stored = json.loads((tmp_path / "ev" / "summary.json").read_text())
    for key in ("episodes", "success", "false_positive", "aborted", "env"):
        assert ev.summary[key] == stored[key]
    assert ev.summary["episodes"] == 2
    assert cov.summary["n_frames"] == aug.summary["frames"]
