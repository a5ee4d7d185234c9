"""The CLI's choice lists: ``--env`` reads the task registry when a command is parsed."""

from __future__ import annotations

from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from dockrl.cli import app
from dockrl.commands import choices
from dockrl.evaluation.envs.docking.scenario import FORWARD
from dockrl.evaluation.tasks.registry import Task, registered_task

LATE = Task(
    "dock-late",
    "dockrl-test/DockLate-v0",
    "dockrl.evaluation.envs.docking.envs:DockForwardEnv",
    ("d", "phi", "alpha"),
    ("cm", "cm", "rad"),
    "dock-forward",
    scenario=FORWARD,
    state_type="test_msgs/msg/LateDockState",
)


def _command(name: str) -> click.Command:
    command = app.get_command(click.Context(app), name)  # imports the command module
    assert command is not None
    return command


def test_a_task_registered_after_import_is_an_env_choice(tmp_path: Path) -> None:
    commands = {name: _command(name) for name in ("evaluate", "teleop-sim", "refine")}
    args = {
        "evaluate": ["policy", "--episodes", "1"],
        "teleop-sim": ["--out", str(tmp_path / "rec")],
        "refine": ["dataset", "--out", str(tmp_path / "out")],
    }
    with registered_task(LATE):
        for name, command in commands.items():
            ctx = command.make_context(name, [*args[name], "--env", "dock-late"])
            assert ctx.params["env"] == "dock-late", name
        assert "dock-late" in CliRunner().invoke(app, ["evaluate", "--help"]).output
        # parsed: the run fails on the missing policy, not on --env
        args_late = ["evaluate", str(tmp_path / "nope"), "--env", "dock-late", "--episodes", "1"]
        res = CliRunner().invoke(app, args_late)
        assert res.exit_code == 1 and "nope" in str(res.exception)
    assert "dock-late" not in CliRunner().invoke(app, ["evaluate", "--help"]).output


def test_an_unknown_env_is_a_usage_error_listing_the_choices() -> None:
    res = CliRunner().invoke(app, ["teleop-sim", "--env", "gridworld", "--out", "x"])
    assert res.exit_code == 2
    assert (
        "Invalid value for '--env': 'gridworld' is not one of 'dock-backward', 'dock-forward'."
        in res.output
    )
    assert "[dock-backward|dock-forward]" in CliRunner().invoke(app, ["refine", "--help"]).output


def test_registry_choice_reads_its_source_on_every_use() -> None:
    source = ["a"]
    choice = choices.RegistryChoice(lambda: source)
    assert choice.convert("a", None, None) == "a"
    source.append("b")
    assert choice.choices == ("a", "b") and choice.convert("b", None, None) == "b"


def test_no_command_writes_a_choice_list_literally() -> None:
    """Every ``click.Choice`` of dockrl/commands reads its list from the library (a literal
    ``click.Choice(["fail", "skip"])`` beside the library's own tuple would drift)."""
    import ast

    import dockrl.commands

    literal = []
    for path in sorted(Path(dockrl.commands.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr == "Choice"
                and node.args
                and isinstance(node.args[0], ast.List | ast.Tuple | ast.Set)
            ):
                literal.append(f"{path.name}:{node.lineno}")
    assert literal == []


@pytest.mark.parametrize(
    ("choice", "expected"),
    [
        ("on_error_choice", ("fail", "skip")),
        ("operator_choice", ("sim", "human")),
        ("wall_choice", ("stay", "end")),
        ("order_choice", ("cyclic", "shuffled")),
    ],
)
def test_lazy_choices_are_the_librarys(choice: str, expected: tuple[str, ...]) -> None:
    from dockrl.commands import choices

    assert getattr(choices, choice)().choices == expected
    assert choices.video_codec_choice().choices[0] == "libsvtav1"
