"""LeRobot trains on every dataset kind dockrl writes (issue 23).

Runs lerobot 0.4.4's own ``lerobot-train`` entry point, 2 steps each of ACT
and of diffusion (small models, CPU, offline, no pretrained backbone) on a
camera ingest, the demo's dataset, a discretized, an augmented and a merged
dataset, a state-only ingest and a third-party corpus recording; every step
must print a finite loss. ``lerobot-dataset-viz`` writes its ``.rrd`` for one
dataset and ``aggregate_datasets`` of two dockrl datasets reads back every
frame. One probe process (tests/interop_scripts/lerobot_train_probe.py) does
all of it, so torch and lerobot are imported once.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dockrl.datasets.lerobot.merge import merge_datasets
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.pipeline.stages.augment import augment_dataset
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
from tests.corpus_cases import CASES

pytestmark = pytest.mark.interop

PROBE = Path(__file__).resolve().parents[1] / "interop_scripts" / "lerobot_train_probe.py"
#: a real `ros2 bag record` (two-component state and action, no camera: so with
#: observation.environment_state, the ingest option under test). A recording whose
#: action has one component does not train: lerobot reads a shape-(1,) feature as a
#: plain column (docs/datasets.md).
CORPUS_FILE = "ros2-db3-turtle-cmd-vel/turtle_cmd_vel.mcap"
MAPS = Path(__file__).resolve().parents[1] / "corpus_maps"

#: Small models so that a step takes seconds on a CPU; what is tested is that the
#: data flows and the loss is finite, not what the policy learns.
POLICIES = {
    "act": [
        "--policy.type=act",
        "--policy.pretrained_backbone_weights=null",
        "--policy.dim_model=64",
        "--policy.n_heads=2",
        "--policy.dim_feedforward=128",
        "--policy.n_encoder_layers=1",
        "--policy.n_decoder_layers=1",
        "--policy.chunk_size=4",
        "--policy.n_action_steps=4",
    ],
    "diffusion": [
        "--policy.type=diffusion",
        "--policy.crop_shape=null",
        "--policy.horizon=8",
        "--policy.n_action_steps=4",
        "--policy.down_dims=[32,64]",
        "--policy.diffusion_step_embed_dim=32",
        "--policy.num_train_timesteps=10",
    ],
}


def _train_argv(root: Path, policy: str, out: Path) -> list[str]:
    return [
        f"--dataset.repo_id=dockrl/{root.name}",
        f"--dataset.root={root}",
        *POLICIES[policy],
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--steps=2",
        "--batch_size=2",
        "--log_freq=1",
        "--num_workers=0",
        "--save_checkpoint=false",
        "--eval_freq=0",
        "--wandb.enable=false",
        f"--output_dir={out}",
    ]


def _datasets(tmp: Path, corpus: Path | None) -> dict[str, Path]:
    """Every kind of dataset dockrl writes, small."""
    rendered = tmp / "rec-rendered"
    analytic = tmp / "rec-analytic"
    record_demonstrations(
        "dock-forward",
        rendered,
        TeleopOptions(n_episodes=2, seed=1, perception="rendered", max_steps=12, keep_failed=True),
    )
    record_demonstrations(
        "dock-forward",
        analytic,
        TeleopOptions(n_episodes=3, seed=2, max_steps=12, keep_failed=True),
    )
    out: dict[str, Path] = {}
    out["camera-ingest"] = ingest(
        [rendered], rendered / "topic_map.toml", tmp / "camera-ingest", IngestOptions(workers=0)
    ).output
    out["state-only"] = ingest(
        [analytic], analytic / "topic_map.toml", tmp / "state-only", IngestOptions(workers=0)
    ).output
    # the demo's dataset: `dockrl demo` ingests rendered demonstrations and discretizes them
    out["demo"] = discretize_dataset(
        out["camera-ingest"], tmp / "demo", "dock-forward", coverage=False
    ).output
    out["discretized"] = discretize_dataset(
        out["state-only"], tmp / "discretized", "dock-forward", coverage=False
    ).output
    out["augmented"] = augment_dataset(
        out["discretized"], tmp / "augmented", mirror=True, noise=1.0
    ).output
    out["merged"] = merge_datasets([out["discretized"], out["augmented"]], tmp / "merged").output
    if corpus is not None:
        case = CASES[CORPUS_FILE]
        out["corpus"] = ingest(
            [corpus / CORPUS_FILE],
            MAPS / case.map,
            tmp / "corpus",
            IngestOptions(workers=0, environment_state=True),
        ).output
    return out


def _corpus_or_none() -> Path | None:
    from tests.conftest import real_recordings_dir

    found = real_recordings_dir()
    if found is None and os.environ.get("DOCKRL_REQUIRE_CORPUS") == "1":
        pytest.fail("DOCKRL_REQUIRE_CORPUS=1 but no real-recordings corpus was found")
    return found


def _run(lerobot_py: str, jobs: list[dict[str, Any]], tmp: Path) -> list[dict[str, Any]]:
    jobs_file, results_file = tmp / "jobs.json", tmp / "results.json"
    jobs_file.write_text(json.dumps(jobs))
    env = {
        **os.environ,
        "HF_HUB_OFFLINE": "1",
        "HF_HOME": str(tmp / "hf-home"),
        "WANDB_MODE": "disabled",
        "OMP_NUM_THREADS": "2",
    }
    proc = subprocess.run(
        [lerobot_py, str(PROBE), str(jobs_file), str(results_file)],
        capture_output=True,
        text=True,
        env=env,
        timeout=3600,
        check=False,
    )
    if proc.returncode != 0 or not results_file.exists():
        pytest.fail(f"lerobot train probe failed:\n{proc.stderr[-4000:]}")
    results: list[dict[str, Any]] = json.loads(results_file.read_text())
    return results


def test_lerobot_trains_act_and_diffusion_on_every_dataset_kind(
    lerobot_py: str, tmp_path: Path
) -> None:
    start = time.perf_counter()
    datasets = _datasets(tmp_path, _corpus_or_none())
    built = time.perf_counter() - start
    jobs: list[dict[str, Any]] = [
        {
            "kind": "train",
            "name": f"{kind}/{policy}",
            "argv": _train_argv(root, policy, tmp_path / "train" / kind / policy),
        }
        for kind, root in datasets.items()
        for policy in POLICIES
    ]
    jobs.append(
        {
            "kind": "viz",
            "name": "viz",
            "root": str(datasets["camera-ingest"]),
            "episode": 0,
            "out": str(tmp_path / "viz"),
        }
    )
    jobs.append(
        {
            "kind": "aggregate",
            "name": "aggregate",
            "roots": [str(datasets["discretized"]), str(datasets["augmented"])],
            "out": str(tmp_path / "aggregated"),
        }
    )
    results = {r["name"]: r for r in _run(lerobot_py, jobs, tmp_path)}
    print(
        f"datasets built in {built:.1f} s, lerobot jobs in "
        f"{time.perf_counter() - start - built:.1f} s"
    )
    failed = {n: r["error"] for n, r in results.items() if not r["ok"]}
    assert not failed, "\n\n".join(f"{n}: {e}" for n, e in failed.items())
    for job in jobs[:-2]:
        res = results[job["name"]]
        steps = res["steps"]
        assert len(steps) == 2, f"{job['name']}: {len(steps)} steps"
        assert res["finite"], f"{job['name']}: loss {[s['loss'] for s in steps]}"
        assert all("loss:" in s["line"] for s in steps)
    rrd = results["viz"]["rrd"]
    assert len(rrd) == 1 and Path(rrd[0]).stat().st_size > 0
    agg = results["aggregate"]
    parts = [DatasetReader(datasets[k]) for k in ("discretized", "augmented")]
    assert agg["frames"] == sum(p.num_frames for p in parts)
    assert agg["episodes"] == sum(p.num_episodes for p in parts)
    want = np.concatenate(
        [p.episode(i).frames["action"] for p in parts for i in range(p.num_episodes)]
    )
    np.testing.assert_allclose(np.asarray(agg["actions"]), want, rtol=0, atol=1e-6)
