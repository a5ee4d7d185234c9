"""Does targeting the failures help? Targeted vs control arm of ``dockrl refine``.

Records a small base dataset with the simulated tele-operator (teleop-sim ->
ingest -> discretize), then runs the refinement loop for several seeds.
Both arms start from the same revision and are evaluated on the same starts
each iteration; the baseline is the control arm (the same number of
demonstrations from uniformly random starts). Prints per seed the success
of both arms per iteration, then the ratio targeted / control of the final
success rate and of the success gained over the base. Last line: one JSON
object.

    .venv/bin/python bench/refine_targeting.py [--env dock-forward] [--base-demos 9]
        [--iterations 3] [--demos 5] [--episodes 30] [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from dockrl.pipeline.refine.loop import CONTROL, TARGETED, RefineConfig
from dockrl.pipeline.refine.sim import run_refine
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.ingest import ingest
from dockrl.pipeline.stages.teleop import record_demonstrations


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="dock-forward", choices=["dock-forward", "dock-backward"])
    ap.add_argument("--base-demos", type=int, default=9)
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--demos", type=int, default=5, help="demonstrations per iteration")
    ap.add_argument("--episodes", type=int, default=30, help="evaluation episodes")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--cells", default="4,4,3")
    args = ap.parse_args()
    cells = tuple(int(v) for v in args.cells.split(","))

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        rep = record_demonstrations(
            args.env, args.base_demos, root / "rec", seed=0, until_kept=True
        )
        ingest(rep.files, rep.topic_map, root / "raw", workers=0)
        base = discretize_dataset(root / "raw", root / "base", args.env, coverage=False).output
        per_seed = {}
        for seed in args.seeds:
            cfg = RefineConfig(
                iterations=args.iterations,
                demos_per_iteration=args.demos,
                eval_episodes=args.episodes,
                target_success=1.0,  # run every iteration
                seed=seed,
                cells=cells,
            )
            result, _ = run_refine(
                base, args.env, root / f"out-{seed}", cfg, hub=root / "hub", repo=f"bench/s{seed}"
            )
            arms = {a: [r["success_rate"] for r in result.arm_rows(a)] for a in (TARGETED, CONTROL)}
            demos = [r["demos_added"] for r in result.arm_rows(TARGETED)]
            per_seed[seed] = {"success": arms, "demos_added": demos}
            print(f"seed {seed}: demos added {demos}")
            for arm, rates in arms.items():
                print(f"  {arm:<9}" + " ".join(f"{r:5.2f}" for r in rates))
    seconds = time.perf_counter() - t0

    def mean(values: list[float]) -> float:
        return sum(values) / len(values)

    final = {a: mean([s["success"][a][-1] for s in per_seed.values()]) for a in (TARGETED, CONTROL)}
    start = mean([s["success"][TARGETED][0] for s in per_seed.values()])
    gain = {a: final[a] - start for a in final}
    ratio_final = final[TARGETED] / final[CONTROL] if final[CONTROL] else float("inf")
    ratio_gain = gain[TARGETED] / gain[CONTROL] if gain[CONTROL] else float("nan")
    print(
        f"base success {start:.3f}; final targeted {final[TARGETED]:.3f}, "
        f"control {final[CONTROL]:.3f}"
    )
    print(f"ratio targeted/control: final success x{ratio_final:.3f}, gain x{ratio_gain:.3f}")
    print(f"{seconds:.1f} s")
    print(
        json.dumps(
            {
                "env": args.env,
                "base_demos": args.base_demos,
                "iterations": args.iterations,
                "demos_per_iteration": args.demos,
                "eval_episodes": args.episodes,
                "seeds": args.seeds,
                "base_success": start,
                "final_success": final,
                "ratio_final_targeted_to_control": ratio_final,
                "ratio_gain_targeted_to_control": ratio_gain,
                "per_seed": per_seed,
                "seconds": seconds,
            }
        )
    )


if __name__ == "__main__":
    main()
