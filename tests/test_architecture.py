"""The package layering of docs/architecture.md, checked on the source: every
``dockrl`` import points down the layer order, and no module imports itself back."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import dockrl

#: Bottom to top; a module may import only its own layer or those before it.
LAYERS = (
    "dockrl._exports",
    "dockrl.errors",
    "dockrl.progress",
    "dockrl.executors",
    "dockrl.io",
    "dockrl.datasets",  # the package docstring; its sub-packages, bottom to top:
    "dockrl.datasets.spec",
    "dockrl.datasets.recordings",
    "dockrl.datasets.lerobot",
    "dockrl.datasets.hub",
    "dockrl.training",
    "dockrl.evaluation",  # metrics, rollouts, reports and plots sit above its envs and tasks:
    "dockrl.evaluation.envs",
    "dockrl.evaluation.tasks",
    "dockrl.evaluation.metrics",
    "dockrl.evaluation.visits",
    "dockrl.evaluation.rollouts",
    "dockrl.evaluation.report",
    "dockrl.evaluation.plots",
    "dockrl.viewer",
    "dockrl.pipeline.stages",
    "dockrl.pipeline.refine",
    "dockrl.pipeline.run",
    "dockrl.experiments",
    "dockrl.commands",
    "dockrl.cli",
)


def _layer(module: str) -> int | None:
    found = None
    for i, prefix in enumerate(LAYERS):
        if module == prefix or module.startswith(prefix + "."):
            found = i
    return found


def _imports() -> dict[str, set[str]]:
    root = Path(dockrl.__file__).parent
    graph: dict[str, set[str]] = {}
    for path in root.rglob("*.py"):
        parts = path.relative_to(root.parent).with_suffix("").parts
        module = ".".join(parts).removesuffix(".__init__")
        targets = graph.setdefault(module, set())
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                if node.module.startswith("dockrl"):
                    targets.add(node.module)
            elif isinstance(node, ast.Import):
                targets.update(a.name for a in node.names if a.name.startswith("dockrl"))
    return graph


def test_every_import_points_down_the_layers() -> None:
    upward = []
    for module, targets in _imports().items():
        mine = _layer(module)
        for target in targets:
            theirs = _layer(target)
            if mine is not None and theirs is not None and theirs > mine:
                upward.append(f"{module} -> {target}")
    assert upward == []


def test_layer_table_covers_every_module() -> None:
    unplaced = [m for m in _imports() if m != "dockrl" and _layer(m) is None]
    assert sorted(unplaced) == ["dockrl.__main__", "dockrl.pipeline"]  # package docstrings


def test_no_import_cycle_between_modules() -> None:
    graph = _imports()
    cycles = []
    state: dict[str, int] = {}  # 1 = on the stack, 2 = done

    def visit(module: str, stack: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph.get(module, ())):
            if state.get(target) == 1:
                cycles.append([*stack[stack.index(target) :], target])
            elif target in graph and target not in state:
                visit(target, [*stack, target])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert cycles == []


def test_a_tasks_scenario_is_looked_up_only_in_the_task_registry() -> None:
    """Outside the registry (``evaluation/tasks/registry.py``) and the env classes that own
    their scenario (``evaluation/envs/docking/envs.py``), nothing in dockrl or bench
    imports a scenario by name: they ask ``get_task(env).scenario``."""
    root = Path(dockrl.__file__).parent.parent
    allowed = {"dockrl/evaluation/tasks/registry.py", "dockrl/evaluation/envs/docking/envs.py"}
    found = []
    for path in sorted(
        [*root.joinpath("dockrl").rglob("*.py"), *root.joinpath("bench").glob("*.py")]
    ):
        rel = path.relative_to(root).as_posix()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.ImportFrom)
                and node.module == "dockrl.evaluation.envs.docking.scenario"
            ):
                names = {a.name for a in node.names} & {"FORWARD", "BACKWARD", "SCENARIOS"}
                if names and rel not in allowed:
                    found.append(f"{rel}: {sorted(names)}")
    assert found == []


def test_every_front_door_exports_what_it_lists() -> None:
    """Each sub-package's ``__all__`` names resolve (lazily) to the module that defines them."""
    import importlib

    packages = [
        "dockrl.io",
        "dockrl.datasets.spec",
        "dockrl.datasets.recordings",
        "dockrl.datasets.lerobot",
        "dockrl.datasets.hub",
        "dockrl.evaluation.tasks",
    ]
    missing = []
    for name in packages:
        package = importlib.import_module(name)
        assert package.__all__, name
        for export in package.__all__:
            value = getattr(package, export)
            module = importlib.import_module(package._EXPORTS[export])
            if getattr(module, export) is not value:
                missing.append(f"{name}.{export}")
    assert missing == []
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = importlib.import_module("dockrl.datasets.hub").nope
