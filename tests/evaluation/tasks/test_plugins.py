"""Tasks other packages register through the ``dockrl.tasks`` entry-point group."""

from __future__ import annotations

from importlib.metadata import EntryPoint
from pathlib import Path
from typing import Any

import pytest

from dockrl.commands import choices
from dockrl.errors import TaskFileError
from dockrl.evaluation.tasks import registry

TASK = Path(__file__).resolve().parents[3] / "examples" / "mountaincar" / "task.toml"


def task_file() -> str:
    """What a third-party package's entry point may load: a task file's path."""
    return str(TASK)


@pytest.fixture
def plugins(monkeypatch: pytest.MonkeyPatch) -> Any:
    """Entry points of the group, as importlib.metadata would list them."""

    def install(*values: str) -> None:
        eps = [EntryPoint(f"p{i}", v, registry.ENTRY_POINT_GROUP) for i, v in enumerate(values)]
        monkeypatch.setattr(
            "importlib.metadata.entry_points",
            lambda group=None: [e for e in eps if group == registry.ENTRY_POINT_GROUP],
        )
        monkeypatch.setattr(registry, "_plugins_loaded", False)

    yield install
    registry.TASKS.pop("mountaincar", None)


def test_an_entry_point_task_is_registered_and_listed(plugins: Any) -> None:
    plugins(f"{__name__}:task_file")
    assert "mountaincar" in registry.task_ids()
    task = registry.get_task("mountaincar")
    assert task.definition is not None and task.definition.env_id == "MountainCar-v0"
    assert "mountaincar" in choices.task_choice().choices  # evaluate --env
    assert "mountaincar" in choices.teleop_task_choice().choices  # teleop-sim --env
    assert "mountaincar" not in choices.docking_task_choice().choices


def test_an_entry_point_that_does_not_import_is_one_line(plugins: Any) -> None:
    plugins("no_such_package_xyz.tasks:task")
    with pytest.raises(TaskFileError, match=r"entry point dockrl.tasks:p0 .*cannot import it"):
        registry.task_ids()


def test_an_entry_point_of_the_wrong_kind(plugins: Any) -> None:
    plugins("math:pi")
    with pytest.raises(TaskFileError, match=r"dockrl.tasks:p0 \(math:pi\): expected a Task"):
        registry.task_ids()
