"""The bench/ scripts still fit the library they call (they are not run by CI otherwise).

Three cheap checks that would have caught what this session's API changes broke:

- every ``from dockrl... import NAME`` in ``bench/*.py`` resolves (a module moved or a
  name renamed fails here, not an hour into a benchmark);
- every call of a name imported from dockrl binds to its signature (positional count
  and keywords: ``evaluate(policy, env, 20, seed=0)`` against ``evaluate(policy, env,
  options)``, ``RefineConfig(control=False)`` after ``control`` went), read with ``ast``;
- the cheapest scripts run end to end with tiny arguments, in a fresh process, and
  their last line (one JSON object) carries the figures of what they were asked.

``bench/memory.py``'s dataset writer is checked in-process on a layout-3 template.
No figure is asserted: these sizes measure nothing.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import json
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
BENCH = sorted((ROOT / "bench").glob("*.py"))


def dockrl_imports(tree: ast.AST) -> dict[str, tuple[str, str | None]]:
    """Local name -> (dockrl module, attribute or None for a module import)."""
    names: dict[str, tuple[str, str | None]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("dockrl"):
            for alias in node.names:
                names[alias.asname or alias.name] = (str(node.module), alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("dockrl") and alias.asname:
                    names[alias.asname] = (alias.name, None)
    return names


def resolve(module: str, attr: str | None) -> Any:
    """The object ``from module import attr`` gives (a submodule too)."""
    mod: ModuleType = importlib.import_module(module)
    if attr is None:
        return mod
    if hasattr(mod, attr):
        return getattr(mod, attr)
    return importlib.import_module(f"{module}.{attr}")


def test_every_dockrl_import_in_bench_resolves() -> None:
    failed, checked = [], 0
    for path in BENCH:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in (a for a in node.names if a.name.startswith("dockrl")):
                    checked += 1
                    try:
                        importlib.import_module(alias.name)
                    except ImportError as err:
                        failed.append(f"{path.name}:{node.lineno}: {alias.name}: {err}")
        for name, (module, attr) in dockrl_imports(tree).items():
            checked += 1
            try:
                resolve(module, attr)
            except (ImportError, AttributeError) as err:
                failed.append(f"{path.name}: {module}.{attr} as {name}: {err}")
    assert checked > 100
    assert not failed, "\n".join(failed)


def call_problems(path: Path) -> tuple[int, list[str]]:
    """(calls checked, the calls of dockrl names in ``path`` that do not bind)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    imported = dockrl_imports(tree)
    checked, problems = 0, []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call) or not isinstance(node.func, ast.Name):
            continue
        if node.func.id not in imported:
            continue
        if any(isinstance(a, ast.Starred) for a in node.args) or any(
            k.arg is None for k in node.keywords
        ):
            continue  # *args / **kwargs: not checkable from the source
        try:
            sig = inspect.signature(resolve(*imported[node.func.id]))
        except (ImportError, AttributeError):
            continue  # reported by the import test above
        except (TypeError, ValueError):
            continue  # a builtin or C callable without a signature
        checked += 1
        try:
            sig.bind(*node.args, **{str(k.arg): k.value for k in node.keywords})
        except TypeError as err:
            problems.append(f"{path.name}:{node.lineno}: {node.func.id}(...): {err}")
    return checked, problems


def test_every_call_of_a_dockrl_name_in_bench_binds_to_its_signature() -> None:
    checked, problems = 0, []
    for path in BENCH:
        n, found = call_problems(path)
        checked, problems = checked + n, problems + found
    assert checked > 100
    assert not problems, "\n".join(problems)


def test_a_call_that_no_longer_binds_is_reported(tmp_path: Path) -> None:
    """The check above on the two calls this session broke (it must be able to fail)."""
    script = tmp_path / "old_calls.py"
    script.write_text(
        "from dockrl.pipeline.stages.evaluate import evaluate\n"
        "from dockrl.pipeline.refine.options import RefineConfig\n"
        "evaluate('policy', 'dock-forward', 20, seed=0)\n"
        "RefineConfig(iterations=1, control=False)\n",
        encoding="utf-8",
    )
    checked, problems = call_problems(script)
    assert checked == 2
    assert len(problems) == 2
    assert "old_calls.py:3: evaluate(...)" in problems[0]
    assert "old_calls.py:4: RefineConfig(...)" in problems[1]
    assert "control" in problems[1]


def run_bench(name: str, *args: str) -> dict[str, Any]:
    """``bench/NAME.py ARGS`` in a fresh process; its last line as JSON."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / f"{name}.py"), *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        check=False,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    last: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return last


def test_task_eval_runs_evaluate_with_its_options() -> None:
    got = run_bench("task_eval", "--episodes", "3", "--repeats", "1", "--demos", "2")
    assert got["episodes"] == 3 and got["repeats"] == 1
    assert got["steps"] > 0 and 0 <= got["success"] <= 3
    assert got["dockrl_s"] > 0 and got["bare_s"] > 0


def test_refine_task_runs_teleop_ingest_and_the_task_refine_loop() -> None:
    got = run_bench(
        "refine_task",
        *("--base-demos", "1", "--iterations", "1", "--demos", "1", "--episodes", "3"),
        *("--seeds", "0"),
    )
    assert got["seeds"] == [0]
    for arm in ("takeover", "random"):
        curve = got["per_seed"]["0"][arm]
        assert len(curve) == 2  # the base policy and one iteration
        assert all(0.0 <= s <= 1.0 for s in curve)


def test_sim_runs_teleop_and_evaluate_with_one_and_two_workers() -> None:
    got = run_bench("sim", "--episodes", "2", "--rendered-episodes", "1", "--eval-episodes", "6")
    assert got["eval_episodes"] == 6
    assert got["workers_identical"] is True
    assert got["teleop_analytic_steps_per_s"] > 0 and got["teleop_rendered_steps_per_s"] > 0


def test_docking_outcomes_runs_both_tasks() -> None:
    got = run_bench("docking_outcomes", "--episodes", "3")
    assert got["episodes"] == 3
    for task in ("forward", "backward"):
        assert sum(got[task]["noisy"]["outcomes"].values()) == 3


def test_memory_bench_writes_a_layout3_template_dataset_that_discretizes(tmp_path: Path) -> None:
    """bench/memory.py's ``write_raw`` on an ingested template (what its refine stage
    merges into): the layout-3 columns are filled and ``dock-forward`` reads them."""
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        memory = importlib.import_module("memory")
    finally:
        sys.path.remove(str(ROOT / "bench"))
    rec = tmp_path / "rec"
    record_demonstrations("dock-forward", rec, TeleopOptions(n_episodes=1, seed=0))
    template = ingest([rec], rec / "topic_map.toml", tmp_path / "tpl", IngestOptions(workers=0))
    raw = memory.write_raw(tmp_path / "raw", [5, 7], template=template.output)
    reader = DatasetReader(raw)
    assert reader.num_frames == 12
    commands = reader.sidecar.action_commands
    assert commands is not None
    for ep in range(2):
        cols = reader.episode(ep).frames
        labels = np.asarray(cols["action_index"]).reshape(-1)
        assert labels.tolist() == ((np.arange(len(labels)) * 7 + ep) % 6).tolist()
        names = reader.info.features["action_index"].names or []
        want = [commands["commands"][names[i]] for i in labels]
        np.testing.assert_allclose(np.asarray(cols["action"]), want, rtol=1e-6)
        assert np.all(np.asarray(cols["observation.state_present"]) == 1.0)
        np.testing.assert_array_equal(
            cols["observation.environment_state"], cols["observation.state"]
        )
    disc = discretize_dataset(raw, tmp_path / "disc", "dock-forward", coverage=False)
    assert (disc.n_frames, disc.dropped_frames) == (12, 0)
