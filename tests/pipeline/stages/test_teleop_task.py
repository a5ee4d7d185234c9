"""teleop-sim on a task file: recordings through the recorder, topic map, task copy,
and the operator's errors (one line naming the file and key, nothing written)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dockrl.errors import PipelineError, TaskFileError
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
from dockrl.pipeline.stages.teleop_task import recordings_task

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "frozenlake"
#: task.toml's state hook (the example keeps it in operator.py)
ROW_COL = "def row_col(observation):\n    return [int(observation) // 4, int(observation) % 4]\n"


def task_copy(
    tmp_path: Path, operator: str | None = None, text_edit: tuple[str, str] = ("", "")
) -> Path:
    """examples/frozenlake in ``tmp_path``, with another operator.py body if given."""
    folder = tmp_path / "task"
    folder.mkdir()
    text = (EXAMPLE / "task.toml").read_text()
    if text_edit[0]:
        text = text.replace(*text_edit)
    (folder / "task.toml").write_text(text)
    body = operator if operator is not None else (EXAMPLE / "operator.py").read_text()
    (folder / "operator.py").write_text(body)
    return folder / "task.toml"


def test_recordings_topic_map_and_task_copy(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    report = record_demonstrations(
        EXAMPLE / "task.toml", out, TeleopOptions(n_episodes=3, seed=0, suboptimal_prob=0.0)
    )
    assert report.kept == 3 and report.steps_kept == [6, 6, 6]
    assert sorted(p.name for p in out.iterdir()) == [
        "episode_0000.mcap", "episode_0001.mcap", "episode_0002.mcap",
        "task.toml", "teleop_report.json", "topic_map.toml",
    ]  # fmt: skip
    assert (out / "task.toml").read_text() == (EXAMPLE / "task.toml").read_text()
    data = json.loads((out / "teleop_report.json").read_text())
    assert data["task"]["name"] == "frozenlake" and data["task"]["env_id"] == "FrozenLake-v1"
    assert data["task"]["kwargs"] == {"map_name": "4x4", "is_slippery": False}
    assert recordings_task([out], None) == data["task"]
    from mcap.reader import make_reader

    with (out / "episode_0000.mcap").open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    topics = {c.topic for c in summary.channels.values()}
    assert topics == {"/task/state", "/task/action", "/task/success"}
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    assert sorted(counts.values()) == [6, 6, 6]  # one message per step on each topic


@pytest.mark.parametrize(
    ("body", "match"),
    [
        (
            ROW_COL + "def act(observation, info):\n    return 'JUMP'\n",
            r"task.toml: operator.function: returned 'JUMP' \(attempt 0, reset seed \d+, step 0\)"
            r", not one of the action labels \['LEFT', 'DOWN', 'RIGHT', 'UP'\]",
        ),
        (
            ROW_COL + "def act(observation, info):\n    raise ValueError('no idea')\n",
            r"task.toml: operator.function: operator.py:act raised ValueError\('no idea'\)",
        ),
        (
            "import no_such_module_xyz\n",
            r"task.toml: operator.function: cannot import 'operator.py'",
        ),
        ("x = 1\n", r"task.toml: operator.function: 'operator.py' has no 'act'"),
    ],
)
def test_bad_operators_write_nothing(tmp_path: Path, body: str, match: str) -> None:
    out = tmp_path / "rec"
    with pytest.raises(TaskFileError, match=match):
        record_demonstrations(task_copy(tmp_path, body), out, TeleopOptions(n_episodes=2, seed=0))
    assert not out.exists()


def test_human_operator_and_starts_are_refused(tmp_path: Path) -> None:
    human = task_copy(tmp_path, text_edit=('"operator.py:act"', '"human"'))
    with pytest.raises(TaskFileError, match=r"task.toml: operator.function: is 'human'"):
        record_demonstrations(human, tmp_path / "rec", TeleopOptions(n_episodes=1))
    with pytest.raises(PipelineError, match=r"teleop-sim: starts: task 'frozenlake' starts from"):
        record_demonstrations(
            EXAMPLE / "task.toml", tmp_path / "rec", TeleopOptions(n_episodes=1, starts=[(0, 0, 0)])
        )
    assert not (tmp_path / "rec").exists()


def test_operator_noise_and_failed_episodes(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    report = record_demonstrations(
        EXAMPLE / "task.toml",
        out,
        TeleopOptions(n_episodes=12, seed=1, suboptimal_prob=0.3, keep_failed=True),
    )
    assert report.suboptimal_actions > 0 and report.kept == 12
    assert set(report.outcomes) <= {"success", "aborted:hole", "aborted:time_limit"}
    assert "aborted:hole" in report.outcomes  # random keys walk into holes
