import json
import re

import pytest

from dockrl.evaluation.report import Section
from dockrl.pipeline.refine.loop import RANDOM, TAKEOVER, RefineConfig, Refiner
from dockrl.pipeline.refine.report import COLUMNS, SUMMARY_COLUMNS, write_refine_report
from tests.evaluation.test_rollouts import wilson_95
from tests.pipeline.refine.test_loop import WS, FakeWorld


def _run(tmp_path):
    world = FakeWorld(radius=0.2)
    cfg = RefineConfig(
        iterations=2, demos_per_iteration=3, eval_episodes=12, cells=(3, 3), stop_at_target=False
    )
    base = FakeWorld.base(tmp_path / "base", [[0.1, 0.1], [0.2, 0.8]])
    return Refiner(world.stages(), cfg, tmp_path / "out").run(base, "org/x@base")


def test_report_has_one_row_per_arm_and_iteration_and_embedded_figures(tmp_path):
    result = _run(tmp_path)
    extra_called = []

    def hook(res):
        extra_called.append(res)
        return [Section("Extra", text="hook section")]

    paths = write_refine_report(
        result, WS, metadata={"dataset": "org/x@base"}, extra=[hook], title="Refine test"
    )
    assert paths.markdown == result.out_dir / "report.md"
    data = json.loads(paths.json.read_text())
    summary = data["sections"][0]["tables"][0]
    assert summary["columns"] == list(SUMMARY_COLUMNS)
    assert [r["arm"] for r in summary["rows"]] == [TAKEOVER, RANDOM]
    for r in summary["rows"]:
        assert r["demos_to_target"] == result.demos_to_target(r["arm"])
        assert r["final_success"] == result.arm_rows(r["arm"])[-1]["success_rate"]
    assert (
        summary["rows"][0]["final_diff_vs_control"]
        == result.arm_rows(TAKEOVER)[-1]["diff_vs_control"]
    )
    assert data["metadata"]["arms"] == summary["rows"]
    table = data["sections"][1]["tables"][0]
    assert table["columns"] == list(COLUMNS)
    rows = table["rows"]
    assert [(r["arm"], r["iteration"]) for r in rows] == [
        (a, k) for k in range(3) for a in (TAKEOVER, RANDOM)
    ]
    assert rows[0]["revision"] == "org/x@base"
    for r in rows:
        outcomes = result.outcomes(r["arm"], r["iteration"]).outcomes
        assert r["n_eval"] == len(outcomes) == 12
        for key in ("success", "false_positive", "aborted"):
            assert r[key] == outcomes.count(key)
        assert r["success_ci"] == pytest.approx(wilson_95(r["success"], 12), abs=1e-9)
    names = [f["name"] for s in data["sections"] for f in s["figures"]]
    assert names[0] == "success-vs-demos"
    assert "failures-takeover-iteration-0" in names and "failures-random-iteration-2" in names
    captions = {f["name"]: f["caption"] for s in data["sections"] for f in s["figures"]}
    last_t = result.arm_rows(TAKEOVER)[-1]
    assert last_t["revision"] in captions["success-vs-demos"]
    assert "12 held-out starts" in captions["success-vs-demos"]
    assert last_t["policy"] in captions["failures-takeover-iteration-2"]
    assert data["sections"][-1]["heading"] == "Extra" and extra_called == [result]
    assert data["metadata"]["stop_reason"] == result.stop_reason

    page = paths.html.read_text()
    srcs = re.findall(r'src="([^"]*)"', page)
    assert len(srcs) == len(names)
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "<link" not in page and "<script" not in page
    md = paths.markdown.read_text()
    body = md.split("## Details")[0]
    assert body.count("| takeover |") == 4 and "figures/success-vs-demos.png" in md


def test_takeover_poses_figure_shows_every_iteration_and_is_absent_without_takeover(tmp_path):
    from dockrl.pipeline.refine.report import takeover_figure

    result = _run(tmp_path)
    fig = takeover_figure(result, landmarks=[(0.0, 0.5)])
    assert fig is not None and fig.name == "takeover-poses"
    assert "2 steps before" not in fig.caption and "3 steps before its end" in fig.caption
    world = FakeWorld(radius=0.2)
    cfg = RefineConfig(iterations=1, demos_per_iteration=2, eval_episodes=8, arms=("random",))
    base = FakeWorld.base(tmp_path / "b2", [[0.1, 0.1]])
    only_random = Refiner(world.stages(), cfg, tmp_path / "o2").run(base, "org/x@base")
    assert takeover_figure(only_random) is None
