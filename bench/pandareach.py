"""examples/pandareach at full size: single vs Gaussian activation against an untrained policy.

panda-gym's PandaReach-v3 (needs ``pip install -e '.[examples]'``), only through the
example's files: ``--demos`` operator demonstrations (``dockrl teleop-sim --task``'s
recorder, MCAP) -> ingest with the recorded topic map -> discretize with
``spec.toml`` -> train single and Gaussian (``--trials``) -> evaluate each on
``--episodes`` episodes of the task (seed 1, Wilson 95 % intervals). The baseline,
measured in the same run on the same episodes: an untrained policy (every action
value tied, so ``greedy-random`` acts at random).

Prints one line per policy (success k / n with its interval, mean steps on success,
the abort reasons)
and the Gaussian-to-random success ratio; the last line is one JSON object.

    .venv/bin/python bench/pandareach.py [--demos 20] [--episodes 200] [--trials 300]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "pandareach"


def _line(name: str, s: dict[str, Any]) -> str:
    lo, hi = s["success_ci"]
    steps = s["mean_steps_success"]
    mean = f"{steps:.1f}" if steps == steps else "n/a"  # NaN without a success
    reasons = ", ".join(f"{k} {v}" for k, v in (s.get("abort_reasons") or {}).items())
    return (
        f"{name:<10} success {s['success']:>3} / {s['episodes']}  "
        f"[{100 * lo:.1f}, {100 * hi:.1f}] %  steps on success {mean}  "
        f"aborted by: {reasons or '-'}"
    )


def main() -> None:
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
    from dockrl.pipeline.stages.train import TrainConfig, train_policy

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=20)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--trials", type=int, default=300)
    args = ap.parse_args()
    task = EXAMPLE / "task.toml"
    out: dict[str, Any] = {"demos": args.demos, "episodes": args.episodes}
    with tempfile.TemporaryDirectory(prefix="pandareach-") as tmp:
        root = Path(tmp)
        record_demonstrations(task, root / "rec", TeleopOptions(n_episodes=args.demos, seed=0))
        ingest(
            [root / "rec"], root / "rec" / "topic_map.toml", root / "ds", IngestOptions(workers=0)
        )
        discretize_dataset(root / "ds", root / "dsd", EXAMPLE / "spec.toml", coverage=False)
        for activation in ("single", "gaussian", "untrained"):
            trials = 0 if activation == "untrained" else args.trials
            kind = "single" if activation == "untrained" else activation
            cfg = TrainConfig(activation=kind, trials=trials)
            train_policy(root / "dsd", root / activation, cfg)
            summary = evaluate(
                root / activation, task, EvaluateOptions(episodes=args.episodes, seed=1)
            ).summary
            print(_line(activation, summary))
            out[activation] = {
                k: summary[k]
                for k in ("success", "success_ci", "mean_steps_success", "abort_reasons")
            }
    base = max(out["untrained"]["success"], 1)
    ratio = out["gaussian"]["success"] / base
    print(f"gaussian / untrained success: {ratio:.2f}")
    print(json.dumps({**out, "gaussian_vs_untrained": ratio}))


if __name__ == "__main__":
    main()
