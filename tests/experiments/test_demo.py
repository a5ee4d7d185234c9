from __future__ import annotations

import json
import re
from typing import Any

import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.spec.discretizer import load_preset
from dockrl.experiments.demo import DemoResult, DemoSettings, pipeline_toml, run_demo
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


@pytest.fixture(scope="module")
def tiny_demo(tmp_path_factory: pytest.TempPathFactory) -> DemoResult:
    return run_demo(tmp_path_factory.mktemp("demo") / "demo", settings=TINY)


def test_demo_end_to_end_then_fully_cached(tiny_demo: DemoResult) -> None:
    first = tiny_demo
    out = first.out
    assert [o.status for o in first.outcomes] == ["ran"] * 8
    # the final dataset is a plain LeRobot root with the take-over arm's added demos
    # (one per failed evaluation episode, at most demos_per_iteration)
    reader = DatasetReader(first.dataset)
    refine = json.loads((out / "run" / "refine" / "report.json").read_text())
    (takeover,) = [a for a in refine["metadata"]["arms"] if a["arm"] == "takeover"]
    assert 1 <= takeover["demos_added"] <= TINY.demos_per_iteration
    n_added = takeover["demos_added"]
    assert reader.num_episodes == TINY.demos + n_added
    side = reader.sidecar
    assert side.spec is not None
    assert side.spec.discretizer == load_preset("dock-forward").discretizer
    origins = [side.episodes[i].origin for i in range(reader.num_episodes)]
    assert origins == ["recording"] * TINY.demos + ["refine"] * n_added
    assert all(side.episodes[i].source_file.endswith(".mcap") for i in range(reader.num_episodes))
    added = [side.episodes[i].extra["refine"] for i in range(TINY.demos, reader.num_episodes)]
    assert all(a["strategy"] == "takeover" and "step" in a for a in added)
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


def test_demo_report_links_the_viewer_and_every_path_is_final(tiny_demo: DemoResult) -> None:
    out = tiny_demo.out
    assert tiny_demo.viewer == out / "viewer" / "index.html" and tiny_demo.viewer.is_file()
    for page in (out / "report.html", out / "run/refine/report.html"):
        html = page.read_text()
        hrefs = re.findall(r'href="([^"]+)"', html)
        assert all((page.parent / h).exists() for h in hrefs), hrefs
        assert ".tmp-" not in html and "{'" not in html  # no temporary paths, no reprs
    assert 'href="viewer/index.html"' in (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    assert "](viewer/index.html)" in md and "| success (95 % CI) |" in md
    data = json.loads((out / "report.json").read_text())
    assert data["metadata"]["stages"]["refine"]["summary"]["report"] == "report.html"


def test_demo_pages_in_a_browser_fit_1280_px_without_errors(
    tiny_demo: DemoResult, browser_page: Any
) -> None:
    out = tiny_demo.out
    for page in (out / "report.html", out / "run/refine/report.html", out / "viewer/index.html"):
        browser_page.goto(page.resolve().as_uri())
        browser_page.wait_for_load_state("load")
        width = browser_page.evaluate("document.documentElement.scrollWidth")
        assert width <= 1280, (page, width)
    # TINY records no camera (analytic perception): the viewer shows the plots alone
    assert browser_page.locator("#cursor").count() == 1
    n_final = DatasetReader(tiny_demo.dataset).num_episodes  # base + the take-over arm's
    assert browser_page.locator("#episodes tbody tr").count() == n_final > TINY.demos
    assert browser_page.errors == []


def test_demo_with_a_relative_out_dir(tmp_path, monkeypatch):
    # the README's `dockrl demo` writes to ./dockrl-demo: paths must not nest or break
    monkeypatch.chdir(tmp_path)
    from pathlib import Path

    res = run_demo(Path("rel-demo"), settings=TINY)
    assert res.dataset.resolve() == (tmp_path / "rel-demo" / "dataset").resolve()
    assert DatasetReader(res.dataset).num_episodes > TINY.demos
