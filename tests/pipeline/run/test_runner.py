from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from dockrl.errors import ConfigError, PipelineError
from dockrl.pipeline.run import runner as R

CALLS: list[str] = []


def _make(ctx: R.StageContext, inputs: list[Path], params: dict[str, Any], out: Path) -> dict:
    CALLS.append(ctx.name)
    out.mkdir()
    text = params.get("text", "x")
    for p in inputs:
        text += (p / "value.txt").read_text() if (p / "value.txt").exists() else ""
    if params.get("fail"):
        (out / "partial.txt").write_text("half")
        raise PipelineError("boom")
    (out / "value.txt").write_text(text)
    return {"length": len(text)}


@pytest.fixture(autouse=True)
def _kinds():
    R.register_stage("fake", R.StageKind(fn=_make))
    CALLS.clear()
    yield
    R.STAGE_KINDS.pop("fake", None)


def _write(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "pipe.toml"
    p.write_text(body)
    return p


PIPE = """
[pipeline]
name = "t"
workdir = "run"

[[stage]]
name = "a"
kind = "fake"
text = "A"

[[stage]]
name = "b"
kind = "fake"
text = "B"
"""


def test_second_run_is_cached_and_outputs_chain(tmp_path):
    spec = R.load_pipeline(_write(tmp_path, PIPE))
    first = R.Runner(spec).run()
    assert [o.status for o in first] == ["ran", "ran"]
    assert (tmp_path / "run" / "b" / "value.txt").read_text() == "BA"
    second = R.Runner(spec).run()
    assert [o.status for o in second] == ["cached", "cached"]
    assert CALLS == ["a", "b"]


def test_changed_param_reruns_only_that_stage_and_dependents(tmp_path):
    R.Runner(R.load_pipeline(_write(tmp_path, PIPE))).run()
    CALLS.clear()
    spec = R.load_pipeline(_write(tmp_path, PIPE.replace('text = "B"', 'text = "C"')))
    out = R.Runner(spec).run()
    assert [o.status for o in out] == ["cached", "ran"]
    assert CALLS == ["b"]


def test_force_reruns_stage_but_unchanged_output_keeps_downstream_cached(tmp_path):
    spec = R.load_pipeline(_write(tmp_path, PIPE))
    R.Runner(spec).run()
    CALLS.clear()
    out = R.Runner(spec, force=["a"]).run()
    assert [o.status for o in out] == ["ran", "cached"]  # same bytes -> same fingerprint


def test_failed_stage_leaves_no_output_and_resume_skips_finished(tmp_path):
    spec = R.load_pipeline(_write(tmp_path, PIPE.replace('text = "B"', 'text = "B"\nfail = true')))
    with pytest.raises(PipelineError, match=r"pipe\.toml: stage 'b' \(fake\): boom$"):
        R.Runner(spec).run()
    assert not (tmp_path / "run" / "b").exists()
    assert not list((tmp_path / "run").glob(".tmp-*"))
    state = json.loads((tmp_path / "run" / R.STATE_FILE).read_text())
    assert list(state["stages"]) == ["a"]
    CALLS.clear()
    R.Runner(R.load_pipeline(_write(tmp_path, PIPE))).run()
    assert CALLS == ["b"]  # resumed after the finished stage


def test_tampered_output_is_rebuilt(tmp_path):
    spec = R.load_pipeline(_write(tmp_path, PIPE))
    R.Runner(spec).run()
    (tmp_path / "run" / "a" / "value.txt").write_text("tampered!")
    CALLS.clear()
    out = R.Runner(spec).run()
    assert out[0].status == "ran"
    assert (tmp_path / "run" / "a" / "value.txt").read_text() == "A"


def test_dry_run_plans_without_running(tmp_path):
    spec = R.load_pipeline(_write(tmp_path, PIPE))
    out = R.Runner(spec).run(dry_run=True)
    assert [o.status for o in out] == ["planned", "planned"]
    assert CALLS == []
    assert not (tmp_path / "run" / "a").exists()


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("[pipeline]\nname='x'\n", "needs at least one \\[\\[stage\\]\\]"),
        ("[[stage]]\nkind='nope'\n", "stage\\[0\\]: kind: unknown stage kind 'nope'"),
        ("[[stage]]\nkind='fake'\n[[stage]]\nkind='fake'\n", "duplicate stage name 'fake'"),
        (
            "[pipeline]\nbogus=1\n[[stage]]\nkind='fake'\n",
            r"pipe\.toml: pipeline\.bogus: unknown key \(allowed: ",
        ),
        ("[pipeline]\nworkers=0\n[[stage]]\nkind='fake'\n", "workers: must be an integer >= 1"),
        ("[[stage]\n", "not valid TOML"),
    ],
)
def test_bad_pipeline_files_name_file_and_key(tmp_path, body, match):
    with pytest.raises(ConfigError, match=match):
        R.load_pipeline(_write(tmp_path, body))


def test_missing_file_and_unknown_force(tmp_path):
    with pytest.raises(ConfigError, match="no such pipeline file"):
        R.load_pipeline(tmp_path / "absent.toml")
    spec = R.load_pipeline(_write(tmp_path, PIPE))
    with pytest.raises(ConfigError, match="force: no stage named zz"):
        R.Runner(spec, force=["zz"])


def test_path_input_is_content_hashed(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "value.txt").write_text("S")
    body = '[pipeline]\nworkdir="run"\n[[stage]]\nname="a"\nkind="fake"\ninput="src"\n'
    spec = R.load_pipeline(_write(tmp_path, body))
    assert R.Runner(spec).run()[0].status == "ran"
    assert R.Runner(spec).run()[0].status == "cached"
    (src / "value.txt").write_text("T")
    assert R.Runner(spec).run()[0].status == "ran"
    assert (tmp_path / "run" / "a" / "value.txt").read_text() == "xT"


def test_stage_errors_name_the_pipeline_file_and_the_stage_once(tmp_path):
    import dockrl.pipeline.run.kinds  # noqa: F401  (registers the built-in kinds)

    body = '[pipeline]\nname = "p"\nworkdir = "run"\n[[stage]]\nname = "demos"\n'
    spec = R.load_pipeline(_write(tmp_path, body + 'kind = "teleop-sim"\nepisodes = "a"\n'))
    with pytest.raises(PipelineError) as info:
        R.Runner(spec).run()
    assert str(info.value) == (
        f"{tmp_path / 'pipe.toml'}: stage 'demos' (teleop-sim): episodes: expected int, got str 'a'"
    )


LINEAGE_PIPE = """
[pipeline]
name = "lineage"
workdir = "run"
repo = "lab/lineage"
hub = "hub"

[[stage]]
name = "recordings"
kind = "teleop-sim"
env = "dock-forward"
episodes = 2
max_steps = 30

[[stage]]
name = "ingested"
kind = "ingest"

[[stage]]
name = "discretized"
kind = "discretize"
spec = "dock-forward"
"""


def test_lineage_leads_from_the_final_dataset_back_to_the_recordings(tmp_path):
    from click.testing import CliRunner

    import dockrl.pipeline.run.kinds  # noqa: F401  (registers the built-in kinds)
    from dockrl.cli import app

    spec = R.load_pipeline(_write(tmp_path, LINEAGE_PIPE))
    outcomes = {o.name: o for o in R.Runner(spec).run()}

    def show(ref: str) -> dict[str, Any]:
        res = CliRunner().invoke(
            app, ["hub", "--hub", str(tmp_path / "hub"), "show", ref, "--json"]
        )
        assert res.exit_code == 0, res.output
        return json.loads(res.output)

    final = show("lab/lineage@discretized")  # each dataset stage has its own branch
    assert final["id"] == outcomes["discretized"].revision and final["stage"] == "discretize"
    ingested = show(f"lab/lineage@{final['inputs']['ingested']}")  # input = a revision id
    assert ingested["id"] == outcomes["ingested"].revision and ingested["branch"] == "ingested"
    # the recordings are no dataset: their input is the content hash of the MCAP directory
    assert ingested["inputs"] == {"recordings": R.tree_hash(tmp_path / "run" / "recordings")}
    assert final["parents"] == [] and ingested["parents"] == []  # not successive on one branch
