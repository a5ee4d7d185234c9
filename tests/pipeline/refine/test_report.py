import json
import re

import numpy as np

from dockrl.evaluation.report import Section
from dockrl.pipeline.refine.loop import CONTROL, TARGETED, RefineConfig, Refiner
from dockrl.pipeline.refine.report import COLUMNS, write_refine_report
from tests.pipeline.refine.test_loop import WS, FakeWorld


def _run(tmp_path):
    world = FakeWorld(radius=0.2)
    cfg = RefineConfig(iterations=2, demos_per_iteration=3, eval_episodes=12, cells=(3, 3))
    base = FakeWorld.write(tmp_path / "base", np.array([[0.1, 0.1], [0.2, 0.8]]))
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
    table = data["sections"][0]["tables"][0]
    assert table["columns"] == list(COLUMNS)
    rows = table["rows"]
    assert [(r["arm"], r["iteration"]) for r in rows] == [
        (a, k) for k in range(3) for a in (TARGETED, CONTROL)
    ]
    assert rows[0]["revision"] == "org/x@base"
    for r in rows:
        lo, hi = r["success_ci"]
        assert lo <= r["success"] / r["n_eval"] <= hi
        assert r["success"] + r["false_positive"] + r["aborted"] == r["n_eval"] == 12
    names = [f["name"] for s in data["sections"] for f in s["figures"]]
    assert names[0] == "success-vs-iteration"
    assert "failures-targeted-iteration-0" in names and "failures-control-iteration-2" in names
    captions = {f["name"]: f["caption"] for s in data["sections"] for f in s["figures"]}
    last_t = result.arm_rows(TARGETED)[-1]
    assert last_t["revision"] in captions["success-vs-iteration"]
    assert last_t["policy"] in captions["failures-targeted-iteration-2"]
    assert data["sections"][-1]["heading"] == "Extra" and extra_called == [result]
    assert data["metadata"]["stop_reason"] == result.stop_reason

    page = paths.html.read_text()
    srcs = re.findall(r'src="([^"]*)"', page)
    assert len(srcs) == len(names)
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "<link" not in page and "<script" not in page
    md = paths.markdown.read_text()
    assert md.count("| targeted |") == 3 and "figures/success-vs-iteration.png" in md
