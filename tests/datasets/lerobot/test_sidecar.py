"""Tests of dockrl.datasets.lerobot.sidecar: the typed meta/dockrl.json, its migration and
the episode provenance kept through ingest -> discretize -> augment -> merge."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.sidecar import (
    REFINE,
    SIDECAR_VERSION,
    EpisodeProvenance,
    Sidecar,
    merge_sidecars,
    stored_discretizer,
)
from dockrl.datasets.spec.discretizer import load_preset
from dockrl.errors import DatasetError, DatasetVersionError, SpecError
from tests.mcap_builders import docking_messages, topic_map_toml, write_ros2
from tests.pipeline.stages.discretize_support import tree_hashes

V1 = Path(__file__).resolve().parents[2] / "fixtures" / "sidecar-v1" / "merged"


def test_a_dataset_written_before_the_typed_sidecar_still_loads() -> None:
    before = tree_hashes(V1)
    reader = DatasetReader(V1)
    side = reader.sidecar
    assert side.version == SIDECAR_VERSION  # migrated on read
    assert side.spec is not None
    assert side.spec.discretizer.shape == (14, 14, 10)  # the dock-forward preset of then
    assert side.spec.discretizer.names == ("d", "phi", "alpha")
    assert side.spec.augment["mirror"]["negate"] == ["phi", "alpha"]
    assert side.action_names == ("F", "B", "L", "R", "TL", "TR")
    assert side.topic_map is not None and side.topic_map["fps"] == 2
    assert side.runs["ingest"]["frames"] == 28  # v1 ingest.report
    assert side.runs["augment"]["transforms"] == {"identity": 2, "mirror": 2}  # v1 augment_run
    assert [side.episodes[i].transform for i in range(6)] == ["identity", "mirror"] * 2 + [
        "identity"
    ] * 2
    assert side.augmented_episodes() == {1, 3}
    assert side.episodes[4] == EpisodeProvenance(
        source_file="recordings/episode_0000.mcap",
        file_episode=0,
        source_episode=0,
        origin=REFINE,  # v1 "refine": true
    )
    assert "refine" not in side.episodes[4].extra
    assert tree_hashes(V1) == before  # reading never rewrites


def test_training_reads_the_old_dataset() -> None:
    from dockrl.pipeline.stages.train import load_training_data

    data = load_training_data(V1)
    assert len(data.demos) == 6 and data.action_names == ["F", "B", "L", "R", "TL", "TR"]
    assert len(load_training_data(V1, include_augmented=False).demos) == 4


def test_round_trip_of_every_field() -> None:
    side = Sidecar(
        spec=load_preset("dock-backward"),
        topic_map={"fps": 2},
        episodes={
            0: EpisodeProvenance(
                source_file="a.mcap",
                file_episode=1,
                source_episode=0,
                source_dataset="org/raw@abc",
                transform="noise",
                params={"sigma": {"d": 1.0}},
                augmented=True,
            ),
            3: EpisodeProvenance(origin=REFINE, extra={"takeover": {"step": 4}}),
        },
        runs={"ingest": {"frames": 9}},
        lineage={"revision": "abc"},
        extra={"other": [1, 2]},
    )
    raw = json.loads(json.dumps(side.to_dict()))
    assert raw["version"] == 3 and "actions" not in raw  # the spec holds them
    back = Sidecar.from_dict(raw)
    assert back.spec is not None and back.spec.to_dict() == side.spec.to_dict()  # type: ignore[union-attr]
    assert back.episodes == side.episodes
    assert back.episodes[3].extra == {"takeover": {"step": 4}}
    assert (back.topic_map, back.runs, back.lineage, back.extra) == (
        side.topic_map,
        side.runs,
        side.lineage,
        side.extra,
    )


def test_bad_sidecars_name_the_field() -> None:
    with pytest.raises(DatasetVersionError, match=r"x\.json: version: 4 is newer"):
        Sidecar.from_dict({"version": 4}, "x.json")
    with pytest.raises(DatasetError, match=r"x\.json: version: expected a positive integer"):
        Sidecar.from_dict({"version": "2"}, "x.json")
    with pytest.raises(DatasetError, match=r"x\.json: episodes\.0\.file_episode: expected an int"):
        Sidecar.from_dict({"version": 2, "episodes": {"0": {"file_episode": "a"}}}, "x.json")
    with pytest.raises(DatasetError, match=r"x\.json: episodes: key 'a' is not an episode index"):
        Sidecar.from_dict({"version": 2, "episodes": {"a": {}}}, "x.json")
    with pytest.raises(SpecError, match=r"x\.json: spec: "):
        Sidecar.from_dict({"version": 2, "spec": {"variables": []}}, "x.json")
    with pytest.raises(DatasetError, match=r"x\.json: actions: expected a list of action names"):
        Sidecar.from_dict({"version": 2, "actions": "F"}, "x.json")


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"layout": 0}, r"layout: expected a positive integer, got 0"),
        ({"layout": True}, r"layout: expected a positive integer, got True"),
        ({"action_commands": {"names": []}}, r"action_commands: expected an object with `comm"),
        ({"spec": ["x"]}, r"spec: expected an object$"),
        ({"topic_map": "m.toml"}, r"topic_map: expected an object$"),
        ({"task": 3}, r"task: expected an object$"),
        ({"episodes": [{}]}, r"episodes: expected an object \(episode index -> provenance\)"),
        ({"episodes": {"0": 5}}, r"episodes\.0: expected an object, got int"),
        ({"runs": ["ingest"]}, r"runs: expected an object \(stage -> summary\)"),
        ({"lineage": "r1"}, r"lineage: expected an object$"),
    ],
)  # fmt: skip
def test_every_malformed_field_is_named(fields: dict[str, object], message: str) -> None:
    with pytest.raises(DatasetError, match=rf"^x\.json: {message}"):
        Sidecar.from_dict({"version": 3, **fields}, "x.json")


def test_empty_runs_and_episodes_and_null_spec_read_as_absent() -> None:
    side = Sidecar.from_dict({"version": 3, "runs": None, "episodes": {}, "spec": None, "k": 1})
    assert side.runs == {} and side.episodes == {} and side.spec is None
    assert side.extra == {"k": 1} and side.to_dict() == {"version": 3, "layout": 3, "k": 1}


def test_v1_discretizer_without_names_takes_the_action_feature_names() -> None:
    disc = load_preset("gridworld-25").discretizer.to_dict()
    side = Sidecar.from_dict({"discretizer": disc}, action_names=["UP", "DOWN", "LEFT", "RIGHT"])
    assert side.action_names == ("UP", "DOWN", "LEFT", "RIGHT")
    with pytest.raises(SpecError, match=r"actions"):
        Sidecar.from_dict({"discretizer": disc})  # nothing to name the actions by
    assert stored_discretizer({"discretizer": disc}) is not None  # a state count needs no names
    assert stored_discretizer({"version": 2}) is None


def test_merge_sidecars_renumbers_and_refuses_other_specs() -> None:
    spec = load_preset("dock-forward")
    a = Sidecar(spec=spec, episodes={0: EpisodeProvenance("a.mcap", 0, 0)})
    b = Sidecar(spec=spec, episodes={1: EpisodeProvenance("b.mcap", 2, 5)})
    merged = merge_sidecars(
        [(a, 2), (b, 2)], labels=["A", "B"], origins=[None, REFINE], summary={"n": 4}
    )
    assert merged.episodes[0] == EpisodeProvenance("a.mcap", 0, 0, "A")
    assert merged.episodes[1] == EpisodeProvenance(source_episode=1, source_dataset="A")
    assert merged.episodes[3] == EpisodeProvenance("b.mcap", 2, 1, "B", origin=REFINE)
    assert merged.runs["merge"] == {"n": 4}
    other = Sidecar(spec=load_preset("dock-backward"))
    with pytest.raises(DatasetError, match=r"^parts\[1\]: meta/dockrl\.json: spec: differs"):
        merge_sidecars([(a, 1), (other, 1)])
    names = Sidecar(actions=("F", "B"))
    with pytest.raises(DatasetError, match=r"^B: meta/dockrl\.json: actions: differs"):
        merge_sidecars([(Sidecar(actions=("F",)), 1), (names, 1)], labels=["A", "B"])


def test_provenance_is_kept_from_the_recording_through_every_stage(tmp_path: Path) -> None:
    from dockrl.pipeline.refine.additions import add_demonstrations
    from dockrl.pipeline.stages.augment import augment_dataset
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest

    rec = tmp_path / "rec"
    rec.mkdir()
    write_ros2(rec / "a.mcap", docking_messages(6, markers=(0, 3), camera=None))
    write_ros2(rec / "b.mcap", docking_messages(4, markers=(0,), camera=None))
    tmap = tmp_path / "map.toml"
    split = '[episodes]\nsplit = "marker"\ntopic = "/episode"\n'
    tmap.write_text(topic_map_toml("ros2", camera=False, extra=split))
    raw = ingest(
        [rec / "a.mcap", rec / "b.mcap"], tmap, tmp_path / "raw", IngestOptions(workers=0)
    ).output
    recs = [(str(rec / "a.mcap"), 0), (str(rec / "a.mcap"), 1), (str(rec / "b.mcap"), 0)]
    got = DatasetReader(raw).sidecar.episodes
    assert [(p.source_file, p.file_episode) for p in got.values()] == recs
    disc = discretize_dataset(raw, tmp_path / "disc", "dock-forward", coverage=False).output
    aug = tmp_path / "aug"
    augment_dataset(disc, aug, mirror=True)
    side = DatasetReader(aug).sidecar
    # per source episode: the original, then its mirror; both name the recording
    assert [(p.source_file, p.file_episode) for p in side.episodes.values()] == [
        r for r in recs for _ in range(2)
    ]
    assert [p.source_episode for p in side.episodes.values()] == [0, 0, 1, 1, 2, 2]
    assert [p.transform for p in side.episodes.values()] == ["identity", "mirror"] * 3
    merged = DatasetReader(add_demonstrations(aug, disc, tmp_path / "merged")).sidecar
    added = [merged.episodes[i] for i in range(6, 9)]
    assert [(p.source_file, p.file_episode, p.origin) for p in added] == [
        (f, e, REFINE) for f, e in recs
    ]
    assert merged.runs["ingest"]["episodes"] == 3 and "augment" in merged.runs
