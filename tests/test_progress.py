"""The one progress protocol: its types, and every long-running function speaking it."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.merge import merge_datasets
from dockrl.evaluation.envs.docking.teleop import TeleopEpisode
from dockrl.evaluation.rollouts import EpisodeRecord
from dockrl.pipeline.stages.augment import augment_dataset
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
from dockrl.pipeline.stages.train import TrainConfig, train_policy
from dockrl.progress import ProgressEvent, Tally, emit, prefixed, say


class Recorder(list[ProgressEvent]):
    """A progress callback that keeps every event."""

    def __call__(self, event: ProgressEvent) -> None:
        assert isinstance(event, ProgressEvent), event  # the one shape, nothing else
        self.append(event)

    def counted(self, stage: str, unit: str) -> list[ProgressEvent]:
        return [e for e in self if e.stage == stage and e.unit == unit]

    def messages(self, stage: str) -> list[str]:
        return [e.message for e in self if e.stage == stage and not e.counted]


def check_counts(events: list[ProgressEvent], total: int | None) -> None:
    """The protocol's rules for one (stage, unit): done never decreases, the total
    stays the same, and finished work ends at done == total."""
    assert events, "no events"
    done = [e.done for e in events]
    assert done == sorted(done), done
    assert {e.total for e in events} == {total}
    if total is not None:
        assert done[-1] == total and all(0 <= d <= total for d in done)


def test_event_fraction_and_counted() -> None:
    assert ProgressEvent("x", "files", 3, 4).fraction == 0.75
    assert ProgressEvent("x", "files", 3, None).fraction is None
    assert ProgressEvent("x", "files", 0, 0).fraction is None
    assert ProgressEvent("x", "files", 9, 4).fraction == 1.0  # clamped
    assert not ProgressEvent("x", message="hello").counted


def test_emit_say_and_prefixed() -> None:
    rec = Recorder()
    emit(rec, "a", unit="files", done=1, total=2, message="m", item=7)
    say(rec, "b", "step")
    emit(prefixed(rec, "outer"), "inner", unit="episodes", done=5, total=6, item="x")
    assert rec == [
        ProgressEvent("a", "files", 1, 2, "m", 7),
        ProgressEvent("b", "", 0, None, "step", None),
        ProgressEvent("outer", "episodes", 5, 6, "", "x"),
    ]
    emit(None, "a", unit="files", done=1, total=2)  # no callback: no error, nothing
    assert prefixed(None, "outer") is None


def test_tally_reports_start_and_each_advance() -> None:
    rec = Recorder()
    t = Tally(rec, "s", "cells", total=3)
    t.advance(2, message="two at once")
    t.advance(item="last")
    assert [(e.done, e.message, e.item) for e in rec] == [
        (0, "", None),
        (2, "two at once", None),
        (3, "", "last"),
    ]
    check_counts(rec, 3)


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Recorder]:
    """teleop -> ingest -> discretize -> augment -> train -> evaluate, one recorder."""
    root = tmp_path_factory.mktemp("progress")
    rec = Recorder()
    tele = record_demonstrations(
        "dock-forward",
        root / "rec",
        TeleopOptions(n_episodes=3, seed=1, max_steps=80),
        progress=rec,
    )
    raw = ingest(
        [root / "rec"], tele.topic_map, root / "raw", IngestOptions(workers=0), progress=rec
    )
    disc = discretize_dataset(
        raw.output, root / "disc", "dock-forward", coverage=False, progress=rec
    )
    aug = augment_dataset(disc.output, root / "aug", mirror=True, progress=rec)
    pol = train_policy(aug.output, root / "pol", TrainConfig(trials=4, seed=0), progress=rec)
    evaluate(pol.output, "dock-forward", EvaluateOptions(episodes=3, seed=0), progress=rec)
    return root, rec


def test_teleop_counts_attempts_with_the_episode(chain: tuple[Path, Recorder]) -> None:
    _, rec = chain
    events = rec.counted("teleop-sim", "attempts")
    check_counts(events, 3)
    finished = [e for e in events if e.done > 0]
    assert all(isinstance(e.item, TeleopEpisode) for e in finished)
    assert [e.message.split(":")[0] for e in finished] == ["attempt 0", "attempt 1", "attempt 2"]


def test_ingest_counts_files_naming_each(chain: tuple[Path, Recorder]) -> None:
    root, rec = chain
    events = rec.counted("ingest", "files")
    n_files = len(list((root / "rec").glob("*.mcap")))
    check_counts(events, n_files)
    assert [e.message for e in events if e.done] == sorted(
        p.name for p in (root / "rec").glob("*.mcap")
    )


def test_ingest_counts_frames_inside_long_recordings(
    chain: tuple[Path, Recorder], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import dockrl.pipeline.stages.ingest_write as ingest_mod
    from dockrl.datasets.lerobot.reader import DatasetReader

    root, _ = chain
    monkeypatch.setattr(ingest_mod, "FRAMES_PER_EVENT", 10)
    rec = Recorder()
    ingest([root / "rec"], root / "rec" / "topic_map.toml", tmp_path / "raw", progress=rec)
    frames = rec.counted("ingest", "frames")
    n = DatasetReader(tmp_path / "raw").num_frames
    assert [e.done for e in frames] == list(range(10, n + 1, 10))  # total unknown ahead
    assert {e.total for e in frames} == {None}
    assert all(e.message.endswith(".mcap") for e in frames)


def test_dataset_stages_count_their_input_episodes(chain: tuple[Path, Recorder]) -> None:
    from dockrl.datasets.lerobot.reader import DatasetReader

    root, rec = chain
    check_counts(rec.counted("discretize", "episodes"), DatasetReader(root / "raw").num_episodes)
    check_counts(rec.counted("augment", "episodes"), DatasetReader(root / "disc").num_episodes)


def test_train_counts_trials(chain: tuple[Path, Recorder]) -> None:
    _, rec = chain
    events = rec.counted("train", "trials")
    check_counts(events, 4)
    assert [e.done for e in events] == [0, 1, 2, 3, 4]  # one per trial, after the start


def test_evaluate_reports_each_episode_record_in_order(chain: tuple[Path, Recorder]) -> None:
    _, rec = chain
    events = rec.counted("evaluate", "episodes")
    check_counts(events, 3)
    records = [e.item for e in events if e.done]
    assert all(isinstance(r, EpisodeRecord) for r in records)
    assert [r.index for r in records] == [0, 1, 2]
    assert events[-1].message == f"episode 2: {records[-1].outcome}"


def test_sharded_ingest_counts_files_as_shards_finish(tmp_path: Path) -> None:
    tele = record_demonstrations(
        "dock-forward", tmp_path / "rec", TeleopOptions(n_episodes=3, seed=2, max_steps=60)
    )
    rec = Recorder()
    ingest(
        [tmp_path / "rec"], tele.topic_map, tmp_path / "raw", IngestOptions(workers=2), progress=rec
    )
    check_counts(rec.counted("ingest", "files"), len(tele.files))
    assert any(m.startswith("merging 2 shards") for m in rec.messages("ingest"))
    check_counts(rec.counted("merge", "episodes"), len(tele.files))


def test_merge_and_hub_count_episodes_files_and_revisions(
    chain: tuple[Path, Recorder], tmp_path: Path
) -> None:
    root, _ = chain
    rec = Recorder()
    merge_datasets([root / "disc", root / "disc"], tmp_path / "merged", progress=rec)
    from dockrl.datasets.lerobot.reader import DatasetReader

    check_counts(rec.counted("merge", "episodes"), 2 * DatasetReader(root / "disc").num_episodes)
    hub = Hub(tmp_path / "hub")
    rec.clear()
    rev = hub.commit("org/demo", root / "disc", message="m", progress=rec)
    files = rec.counted("hub", "files")
    hashed = set(rev.files) - {"meta/dockrl.json"}  # the sidecar is stored apart
    check_counts(files, len(hashed))
    assert {e.message for e in files if e.done} == hashed
    rec.clear()
    hub.verify(progress=rec)
    check_counts(rec.counted("hub", "revisions"), 1)


def test_runner_labels_stage_events_with_the_pipeline_stage_name(tmp_path: Path) -> None:
    from dockrl.pipeline.run import kinds
    from dockrl.pipeline.run.runner import Runner, load_pipeline

    del kinds  # registers the stage kinds
    toml = tmp_path / "pipeline.toml"
    toml.write_text(
        '[pipeline]\nname = "p"\nworkdir = "work"\n\n'
        '[[stage]]\nname = "demos"\nkind = "teleop-sim"\n'
        'env = "dock-forward"\nepisodes = 2\nmax_steps = 60\n'
    )
    rec = Recorder()
    Runner(load_pipeline(toml), progress=rec).run()
    assert rec.messages("demos") == ["tele-operating 2 dock-forward demonstrations"]
    events = rec.counted("demos", "attempts")  # teleop-sim's events, relabelled
    assert events and events[-1].done >= 2 and events[-1].total is None  # until_kept
    assert not rec.counted("teleop-sim", "attempts")
