from __future__ import annotations

import json

from dockrl.datasets.reader import DatasetReader
from dockrl.experiments.demo import DemoSettings, pipeline_toml, run_demo
from dockrl.pipeline.run.runner import parse_pipeline

TINY = DemoSettings(
    demos=3,
    trials=20,
    eval_episodes=4,
    refine_eval_episodes=4,
    demos_per_iteration=2,
    teleop_perception="analytic",
)


def test_pipeline_toml_parses_into_the_documented_stages(tmp_path):
    import tomllib

    from dockrl.pipeline.run import kinds  # noqa: F401  (registers kinds)

    text = pipeline_toml(DemoSettings(), workers=2, executor="local", seed=3)
    spec = parse_pipeline(tomllib.loads(text), tmp_path / "pipeline.toml")
    assert [s.kind for s in spec.stages] == [
        "teleop-sim",
        "ingest",
        "discretize",
        "train",
        "train",
        "evaluate",
        "evaluate",
        "refine",
    ]
    assert spec.workers == 2 and spec.seed == 3
    by = {s.name: s for s in spec.stages}
    assert by["policy-gaussian"].input == ["discretized"]
    assert by["eval-single"].input == ["policy-single"]
    assert by["recordings"].params["episodes"] == 9  # the paper's forward protocol


def test_demo_end_to_end_then_fully_cached(tmp_path):
    out = tmp_path / "demo"
    first = run_demo(out, settings=TINY)
    assert [o.status for o in first.outcomes] == ["ran"] * 8
    # the final dataset is a plain LeRobot root with the take-over arm's added demos
    # (one per failed evaluation episode, at most demos_per_iteration)
    reader = DatasetReader(first.dataset)
    refine = json.loads((out / "run" / "refine" / "report.json").read_text())
    (takeover,) = [a for a in refine["metadata"]["arms"] if a["arm"] == "takeover"]
    assert 1 <= takeover["demos_added"] <= TINY.demos_per_iteration
    assert reader.num_episodes == TINY.demos + takeover["demos_added"]
    added = [reader.metadata["episodes"][str(i)]["refine"] for i in range(TINY.demos, 3 + 1)]
    assert added[0]["strategy"] == "takeover"
    assert "discretizer" in reader.metadata
    report = json.loads(first.report_json.read_text())
    rows = report["sections"][0]["tables"][0]["rows"]
    ours = [r for r in rows if r["source"].startswith("dockrl")]
    assert [r["activation"] for r in ours] == ["single", "gaussian"]
    for r in ours:
        assert r["episodes"] == TINY.eval_episodes
        assert r["success"] + r["false_positive"] + r["aborted"] == TINY.eval_episodes
    assert any(s["heading"].startswith("Refinement") for s in report["sections"])
    html = first.report_html.read_text()
    assert html.count("data:image/png;base64,") >= 2
    assert 'src="http' not in html
    second = run_demo(out, settings=TINY)
    assert [o.status for o in second.outcomes] == ["cached"] * 8


def test_demo_with_a_relative_out_dir(tmp_path, monkeypatch):
    # the README's `dockrl demo` writes to ./dockrl-demo: paths must not nest or break
    monkeypatch.chdir(tmp_path)
    from pathlib import Path

    res = run_demo(Path("rel-demo"), settings=TINY)
    assert res.dataset.resolve() == (tmp_path / "rel-demo" / "dataset").resolve()
    assert DatasetReader(res.dataset).num_episodes > TINY.demos
