"""``--overwrite`` never takes an input, the hub, the current directory, ``/`` or home with it.

Each probe puts an input inside the output a stage would replace, runs the stage
through the CLI with ``--overwrite``, and asserts one line on stderr naming both
paths, exit 1, and every input byte for byte as it was.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import pytest

from dockrl.cli import main
from dockrl.datasets.hub.store import Hub
from dockrl.errors import OutputOverlapError, PipelineError
from dockrl.io.outputs import refuse_existing
from dockrl.pipeline.run import runner as R
from tests.datasets.hub.support import make_dataset
from tests.mcap_builders import docking_messages, topic_map_toml, write_ros2
from tests.pipeline.stages.discretize_support import forward_dataset, ramp


def snapshot(root: Path) -> dict[str, str]:
    """Every file (and symlink) under ``root``: relative path -> sha256 of the bytes."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def refused(argv: list[str], capsys: pytest.CaptureFixture[str], *names: object) -> str:
    """Run ``dockrl ARGV``; assert exit 1 and one stderr line naming every ``names``."""
    with pytest.raises(SystemExit) as exit_:
        main([str(a) for a in argv])
    assert exit_.value.code == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    for name in names:
        assert str(name) in lines[0], (name, lines[0])
    return lines[0]


def test_ingest_into_a_parent_of_the_recordings_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    work = tmp_path / "w"
    (work / "recs").mkdir(parents=True)
    write_ros2(work / "recs" / "a.mcap", docking_messages(3))
    (work / "map.toml").write_text(topic_map_toml("ros2"))
    before = snapshot(work)
    args = ["ingest", work / "recs", "--topic-map", work / "map.toml", "--out", work]
    line = refused([*args, "--overwrite"], capsys, work, work / "recs")
    assert "contains the input" in line
    assert snapshot(work) == before
    # the topic map alone inside --out is an input too
    other = tmp_path / "recs2"
    other.mkdir()
    write_ros2(other / "a.mcap", docking_messages(3))
    args = ["ingest", other, "--topic-map", work / "map.toml", "--out", work, "--overwrite"]
    refused(args, capsys, work, work / "map.toml")
    assert snapshot(work) == before


def test_ingest_report_may_not_be_a_recording(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    recs = tmp_path / "recs"
    recs.mkdir()
    write_ros2(recs / "a.mcap", docking_messages(3))
    (tmp_path / "map.toml").write_text(topic_map_toml("ros2"))
    before = snapshot(recs)
    args = ["ingest", recs, "--topic-map", tmp_path / "map.toml", "--out", tmp_path / "ds"]
    refused([*args, "--report", recs / "a.mcap"], capsys, recs / "a.mcap")
    assert snapshot(recs) == before and not (tmp_path / "ds").exists()


def test_discretize_augment_merge_train_into_a_parent_of_the_source_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    work = tmp_path / "w"
    raw = forward_dataset(work / "raw", [ramp(5), ramp(4, 1)], images=False)
    disc = work / "disc"
    main(["discretize", str(raw), "--spec", "dock-forward", "--out", str(disc), "--no-coverage"])
    spec = work / "spec.toml"
    spec.write_text(
        '[[variables]]\nname = "d"\nrange = [10, 50]\nbins = 4\n'
        '[actions]\nnames = ["F", "B", "L", "R", "TL", "TR"]\n',
        encoding="utf-8",
    )
    before = snapshot(work)
    for argv, inner in [
        (["discretize", raw, "--spec", "dock-forward", "--out", work], raw),
        (["augment", disc, "--mirror", "--out", work], disc),
        (["merge", raw, raw, "--out", work], raw),
        (["train", disc, "--out", work, "--trials", "1"], disc),
    ]:
        refused([*argv, "--overwrite"], capsys, work, inner)
        assert snapshot(work) == before, argv[0]
    # a spec file inside --out is an input too
    outside = forward_dataset(tmp_path / "raw2", [ramp(3)], images=False)
    argv = ["discretize", outside, "--spec", spec, "--out", work, "--overwrite"]
    refused(argv, capsys, work, spec)
    assert snapshot(work) == before


def test_evaluate_into_a_parent_of_the_policy_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    raw = forward_dataset(tmp_path / "raw", [ramp(5)], images=False)
    disc, work = tmp_path / "disc", tmp_path / "w"
    main(["discretize", str(raw), "--spec", "dock-forward", "--out", str(disc), "--no-coverage"])
    main(["train", str(disc), "--out", str(work / "policy"), "--trials", "1"])
    before = snapshot(work)
    argv = ["evaluate", work / "policy", "--env", "dock-forward", "--episodes", "1", "--out", work]
    refused([*argv, "--overwrite"], capsys, work, work / "policy")
    assert snapshot(work) == before


def test_hub_checkout_over_a_directory_holding_the_hub_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    work = tmp_path / "w"
    hub = work / "hub"
    Hub(hub).commit("lab/a", make_dataset(tmp_path / "ds"), message="m")
    before = snapshot(work)
    argv = ["hub", "--hub", hub, "checkout", "lab/a", work, "--overwrite"]
    line = refused(argv, capsys, work, hub)
    assert "contains the input" in line
    assert snapshot(work) == before
    refused(["hub", "--hub", hub, "checkout", "lab/a", hub, "--overwrite"], capsys, hub)
    assert snapshot(work) == before and Hub(hub).log("lab/a")


def test_view_into_a_parent_of_the_dataset_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    work = tmp_path / "w"
    raw = forward_dataset(work / "raw", [ramp(3)], images=False)
    before = snapshot(work)
    refused(["view", raw, "--out", work], capsys, work, raw)
    assert snapshot(work) == before


def test_the_current_directory_and_home_are_never_replaced(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    raw = forward_dataset(tmp_path / "raw", [ramp(3)], images=False)
    here = tmp_path / "project" / "sub"
    here.mkdir(parents=True)
    (here / "mine.txt").write_text("keep")
    monkeypatch.chdir(here)
    argv = ["discretize", raw, "--spec", "dock-forward", "--out", tmp_path / "project"]
    line = refused([*argv, "--overwrite"], capsys, tmp_path / "project", here)
    assert "current directory" in line
    refused(
        ["teleop-sim", "--env", "dock-forward", "--episodes", "1", "--out", ".", "--overwrite"],
        capsys,
        here,
    )
    home = tmp_path / "home"
    home.mkdir()
    (home / "notes.txt").write_text("keep")
    monkeypatch.setenv("HOME", str(home))
    refused([*argv[:-1], home, "--overwrite"], capsys, home, "home directory")
    assert (here / "mine.txt").read_text() == "keep" and (home / "notes.txt").read_text() == "keep"


def test_root_is_never_an_output_and_symlinked_outputs_are_judged_by_their_own_name(
    tmp_path: Path,
) -> None:
    with pytest.raises(OutputOverlapError, match=r"^/: is /; dockrl never writes over /"):
        refuse_existing("/", True)
    src = tmp_path / "src"
    src.mkdir()
    (src / "x").write_text("x")
    link = tmp_path / "link"
    link.symlink_to(src)  # replacing the link replaces the link, not src
    assert refuse_existing(link, True, inputs=[src]) == link
    via = tmp_path / "via"
    via.symlink_to(tmp_path)  # an input reached through a symlinked parent is still inside
    with pytest.raises(OutputOverlapError, match=r"src: contains the input .*via/src/x"):
        refuse_existing(src, True, inputs=[via / "src" / "x"])
    # a name that exists nowhere (a preset) is not an input that could be lost
    assert refuse_existing(src, True, inputs=["dock-forward"]) == src


def _fake(ctx: R.StageContext, inputs: list[Path], params: dict[str, Any], out: Path) -> dict:
    out.mkdir()
    (out / "value.txt").write_text("v")
    return {}


def test_run_refuses_a_stage_whose_directory_holds_its_input(tmp_path: Path) -> None:
    R.register_stage("fake-contain", R.StageKind(fn=_fake))
    try:
        keep = tmp_path / "run" / "a" / "keep"
        keep.mkdir(parents=True)
        (keep / "data.txt").write_text("precious")
        pipe = tmp_path / "pipe.toml"
        pipe.write_text(
            '[pipeline]\nname = "t"\nworkdir = "run"\n'
            '[[stage]]\nname = "a"\nkind = "fake-contain"\ninput = "run/a/keep"\n'
        )
        spec = R.load_pipeline(pipe)
        with pytest.raises(PipelineError, match=r"stage 'a' .*run/a: contains the input .*keep"):
            R.Runner(spec).run()
        assert (keep / "data.txt").read_text() == "precious"
    finally:
        R.STAGE_KINDS.pop("fake-contain", None)


def test_teleop_on_a_task_file_never_deletes_recordings_around_the_cwd_or_home(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """teleop-sim --task --overwrite deletes the MCAP files of its output: the same rule as
    the docking teleop (one shared prepare_output), checked before any deletion."""
    from dockrl.evaluation.tasks.registry import resolve_task
    from dockrl.pipeline.stages.teleop import TeleopOptions
    from dockrl.pipeline.stages.teleop_task import record_task_demonstrations

    task = resolve_task(str(Path(__file__).resolve().parents[2] / "examples/mountaincar/task.toml"))
    home = tmp_path / "home"
    home.mkdir()
    (home / "run.mcap").write_bytes(b"keep")
    monkeypatch.setenv("HOME", str(home))
    with pytest.raises(OutputOverlapError, match="home directory"):
        record_task_demonstrations(task, home, TeleopOptions(n_episodes=1, overwrite=True))
    monkeypatch.chdir(home)
    with pytest.raises(OutputOverlapError, match="current directory"):
        record_task_demonstrations(task, tmp_path, TeleopOptions(n_episodes=1, overwrite=True))
    assert (home / "run.mcap").read_bytes() == b"keep"
