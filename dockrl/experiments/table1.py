"""``dockrl reproduce table1``: the paper's grid-world experiment (Section 4, Table 1).

Three tele-operated demonstrations (the central path and the two side
borders, then along the goal's border; 96 actions, 15.4% of the cells) are
written as a LeRobot v3.0 dataset through :class:`DatasetWriter`, read back
with :class:`DatasetReader` and replayed for 300 trials with single and with
Gaussian state activation. Each seed tests from 100 random start cells in
both test modes (softmax with beta = 500, and greedy); the random policy is
the softmax of an untrained (all-zero) network, i.e. uniformly random moves.

Choices the paper leaves open are parameters of :class:`Table1Config`:
goal cell (12, 24) (top border, centre), routes (waypoints, see
:func:`paper_routes`), ``wall="stay"``, a step cap of 50,000 per test episode
and the test mode.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.gridworld import (
    ACTION_NAMES,
    MOVES,
    GridWorld,
    evaluate_q_groups,
    greedy_analysis,
)
from dockrl.evaluation.metrics import step_stats
from dockrl.evaluation.rollouts import child_sequence
from dockrl.pipeline.stages.train import TrainConfig, fit_policy, load_training_data
from dockrl.progress import Progress, say
from dockrl.training.hyperparameters import BETA, EPSILON, GAMMA, RADIUS, SIGMA, TRIALS
from dockrl.training.selection import SELECTIONS

#: The paper's Table 1 (mean steps, STD, 95% CI).
PAPER_TABLE1: dict[str, dict[str, float]] = {
    "single": {"mean_steps": 86.74, "std": 107.59, "ci95": 21.09},
    "gaussian": {"mean_steps": 36.01, "std": 38.53, "ci95": 7.55},
    "teleop": {"mean_steps": 33.00, "std": 6.93, "ci95": 7.84},
    "random": {"mean_steps": 3072.0, "std": math.nan, "ci95": math.nan},
}
ROWS = ("single", "gaussian", "teleop", "random")

Waypoints = Sequence[tuple[int, int]]


def paper_routes(size: int = 25, goal: tuple[int, int] = (12, 24)) -> list[list[tuple[int, int]]]:
    """Default routes: the central path and both side borders, then along the goal's row.

    >>> [r[0] for r in paper_routes()]
    [(12, 0), (0, 0), (24, 0)]
    """
    gx, gy = goal
    return [
        [(gx, 0), (gx, gy)],
        [(0, 0), (0, gy), (gx, gy)],
        [(size - 1, 0), (size - 1, gy), (gx, gy)],
    ]


def route_actions(waypoints: Waypoints) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Cells ``(T, 2)`` (before each move) and actions ``(T,)`` along axis-aligned legs.

    >>> cells, acts = route_actions([(0, 0), (0, 2), (1, 2)])
    >>> cells.tolist(), acts.tolist()
    ([[0, 0], [0, 1], [0, 2]], [0, 0, 3])
    """
    cells: list[tuple[int, int]] = []
    acts: list[int] = []
    cur = tuple(int(v) for v in waypoints[0])
    for wp in waypoints[1:]:
        nxt = (int(wp[0]), int(wp[1]))
        if cur[0] != nxt[0] and cur[1] != nxt[1]:
            msg = f"table1: routes: leg {cur} -> {nxt} is not axis-aligned"
            raise EvaluationError(msg)
        while cur != nxt:
            d = (int(np.sign(nxt[0] - cur[0])), int(np.sign(nxt[1] - cur[1])))
            a = int(np.flatnonzero(np.all(np.array(d) == MOVES, axis=1))[0])
            cells.append((cur[0], cur[1]))
            acts.append(a)
            cur = (cur[0] + d[0], cur[1] + d[1])
    return np.array(cells, dtype=np.int64).reshape(-1, 2), np.array(acts, dtype=np.int64)


@dataclass(frozen=True)
class Table1Config:
    """Everything the grid-world experiment depends on."""

    size: int = 25
    goal: tuple[int, int] = (12, 24)
    wall: str = "stay"
    routes: tuple[tuple[tuple[int, int], ...], ...] | None = None  # None: paper_routes
    trials: int = TRIALS
    sigma: float = SIGMA
    radius: float | None = RADIUS
    gamma: float = GAMMA
    epsilon: float = EPSILON
    beta: float = BETA
    order: str = "cyclic"
    n_test: int = 100
    max_steps: int = 50_000
    seeds: int = 10
    primary_mode: str = "greedy-random"


#: The random stream (child of each seed's SeedSequence) of each test mode; fixed
#: numbers, so the results do not depend on the order the modes are listed in.
STREAM = {"greedy": 1, "greedy-random": 2, "softmax": 3}


def write_teleop_dataset(root: Path, cfg: Table1Config) -> Path:
    """Write the tele-operated demonstrations as a discretized LeRobot v3.0 dataset."""
    from dockrl.datasets.lerobot.info import Feature
    from dockrl.datasets.lerobot.layout import commands_metadata
    from dockrl.datasets.lerobot.sidecar import Sidecar
    from dockrl.datasets.lerobot.writer import DatasetWriter
    from dockrl.datasets.spec.discretizer import ActionMap, Discretizer, SpecBundle

    world = GridWorld(cfg.size, cfg.goal, cfg.wall)
    routes = cfg.routes or paper_routes(cfg.size, cfg.goal)
    if cfg.size == 25:
        disc = Discretizer.from_preset("gridworld-25")
    else:
        disc = Discretizer.integer_grid({"x": (0, cfg.size - 1), "y": (0, cfg.size - 1)})
    features = {
        "observation.state": Feature("float32", (2,), ["x", "y"]),
        "action": Feature("float32", (2,), ["dx", "dy"]),  # the move (layout 3)
        "next.reward": Feature("float32", (1,)),
        "next.done": Feature("bool", (1,)),
        "next.success": Feature("bool", (1,)),
        "observation.state_bins": Feature("int64", (2,), ["x", "y"]),
        "observation.state_index": Feature("int64", (1,)),
        "action_index": Feature("int64", (1,), list(ACTION_NAMES)),
    }
    commands = commands_metadata(ACTION_NAMES, ["dx", "dy"], MOVES.tolist())
    with DatasetWriter(root, fps=1, features=features, robot_type="gridworld") as writer:
        spec = SpecBundle(disc, ActionMap(tuple(ACTION_NAMES)), {}, "table1 grid world")
        for key, value in Sidecar(spec=spec, action_commands=commands).to_dict().items():
            writer.set_metadata(key, value)
        for k, wps in enumerate(routes):
            cells, acts = route_actions(wps)
            end = tuple(int(v) for v in wps[-1])
            if end != world.goal:
                msg = f"table1: routes[{k}]: ends at {end}, not at the goal {world.goal}"
                raise EvaluationError(msg)
            bins, index = disc.transform(cells.astype(np.float64))
            T = len(acts)
            for t in range(T):
                last = t == T - 1
                writer.add_frame(
                    {
                        "observation.state": cells[t].astype(np.float32),
                        "action": MOVES[acts[t]].astype(np.float32),
                        "next.reward": 1.0 if last else 0.0,
                        "next.done": last,
                        "next.success": last,
                        "observation.state_bins": bins[t],
                        "observation.state_index": index[t],
                        "action_index": acts[t],
                    },
                    task="reach the goal cell",
                )
            writer.save_episode()
        return writer.finalize()


def _row(steps_per_seed: list[NDArray[np.int64]], extra: dict[str, Any]) -> dict[str, Any]:
    stats = [step_stats(s) for s in steps_per_seed]
    means = np.array([s.mean for s in stats])
    stds = np.array([s.std for s in stats])
    cis = np.array([s.ci95 for s in stats])
    sd = lambda a: float(a.std(ddof=1)) if len(a) > 1 else 0.0  # noqa: E731
    out: dict[str, Any] = {
        "mean_steps": float(means.mean()),
        "std": float(stds.mean()),
        "ci95": float(cis.mean()),
        "over_seeds": {
            "mean_steps": [float(means.mean()), sd(means)],
            "std": [float(stds.mean()), sd(stds)],
            "ci95": [float(cis.mean()), sd(cis)],
        },
        "per_seed_mean_steps": [float(m) for m in means],
        "pooled": step_stats(np.concatenate(steps_per_seed)).to_dict(),
    }
    out.update(extra)
    return out


@dataclass
class Table1Result:
    config: Table1Config
    rows: dict[str, dict[str, Any]]
    dataset: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        cfg = asdict(self.config)
        cfg["routes"] = [
            list(map(list, r))
            for r in (self.config.routes or paper_routes(self.config.size, self.config.goal))
        ]
        return {**self.rows, "paper": PAPER_TABLE1, "config": cfg, "dataset": self.dataset}


def reproduce_table1(
    cfg: Table1Config | None = None,
    *,
    workdir: str | Path | None = None,
    progress: Progress | None = None,
) -> Table1Result:
    """Run the whole grid-world experiment (see the module doc)."""
    cfg = cfg or Table1Config()
    if cfg.seeds < 1 or cfg.n_test < 2:
        msg = f"table1: seeds, n_test: need >= 1 and >= 2, got {cfg.seeds}, {cfg.n_test}"
        raise EvaluationError(msg)
    if cfg.primary_mode not in SELECTIONS:
        msg = f"table1: primary_mode: expected one of {list(SELECTIONS)}, got {cfg.primary_mode!r}"
        raise EvaluationError(msg)
    world = GridWorld(cfg.size, cfg.goal, cfg.wall)
    with tempfile.TemporaryDirectory(prefix="dockrl-table1-") as tmp:
        root = Path(workdir) if workdir is not None else Path(tmp)
        ds = write_teleop_dataset(root / "gridworld-teleop", cfg)
        data = load_training_data(ds)
    lengths = np.array([len(d) for d in data.demos], dtype=np.int64)
    cells = np.unique(np.concatenate([d.bins for d in data.demos]), axis=0)
    dataset_info = {
        "episodes": len(data.demos),
        "frames": int(lengths.sum()),
        "lengths": lengths.tolist(),
        "coverage": len(cells) / world.n_states,
        "content_hash": data.source["content_hash"],
    }
    rows: dict[str, dict[str, Any]] = {}
    modes = SELECTIONS
    base = np.random.SeedSequence(20120101)
    seed_seqs = base.spawn(cfg.seeds)
    starts = [world.random_starts(cfg.n_test, np.random.default_rng(s)) for s in seed_seqs]
    for act in ("single", "gaussian"):
        say(progress, "table1", f"training {act} activation ({cfg.trials} trials)")
        per_mode: dict[str, list[NDArray[np.int64]]] = {m: [] for m in modes}
        capped = {m: 0 for m in modes}
        traps: list[int] = []
        tables: list[NDArray[np.float64]] = []
        for ss in seed_seqs:
            if not tables or cfg.order != "cyclic":  # cyclic replay is deterministic
                tcfg = TrainConfig(
                    activation=act, sigma=cfg.sigma, radius=cfg.radius, trials=cfg.trials,
                    order=cfg.order, seed=int(ss.generate_state(1)[0]), gamma=cfg.gamma,
                    epsilon=cfg.epsilon, beta=cfg.beta,
                )  # fmt: skip
                model = fit_policy(data, tcfg).model
                q = model.q_table()  # type: ignore[attr-defined]
                traps.append(greedy_analysis(q, world).trap_states)
            tables.append(q)
        say(
            progress,
            "table1",
            f"testing {act} activation ({cfg.seeds} seeds x {cfg.n_test} starts)",
        )
        for mode in modes:
            # child STREAM[mode] of each seed: the same test stream for both activations
            rngs = [np.random.default_rng(child_sequence(ss, STREAM[mode])) for ss in seed_seqs]
            if cfg.order == "cyclic":
                results = evaluate_q_groups(
                    tables[0], world, starts, rngs, mode=mode, beta=cfg.beta,
                    max_steps=cfg.max_steps,
                )  # fmt: skip
            else:
                results = [
                    evaluate_q_groups(
                        tables[k], world, [starts[k]], [rngs[k]], mode=mode, beta=cfg.beta,
                        max_steps=cfg.max_steps,
                    )[0]
                    for k in range(cfg.seeds)
                ]  # fmt: skip
            per_mode[mode] = [r.steps for r in results]
            capped[mode] = sum(r.n_capped for r in results)
        primary = cfg.primary_mode
        extra: dict[str, Any] = {
            "mode": primary,
            "capped": capped[primary],
            "greedy_trap_states": int(np.mean(traps)),
        }
        for m in modes:
            if m != primary:
                extra[m] = _row(per_mode[m], {"mode": m, "capped": capped[m]})
        rows[act] = _row(per_mode[primary], extra)
    rows["teleop"] = _row([lengths] * cfg.seeds, {"mode": "demonstrations"})
    say(progress, "table1", "random policy")
    zeros = np.zeros((4, world.n_states))
    rngs = [np.random.default_rng(child_sequence(ss, 0)) for ss in seed_seqs]
    results = evaluate_q_groups(
        zeros, world, starts, rngs, mode="softmax", beta=cfg.beta, max_steps=cfg.max_steps
    )
    rand_steps = [r.steps for r in results]
    rand_capped = sum(r.n_capped for r in results)
    rows["random"] = _row(rand_steps, {"mode": "softmax (untrained)", "capped": rand_capped})
    return Table1Result(cfg, rows, dataset_info)


def format_table1(result: Table1Result) -> str:
    """The paper's Table 1 beside the measured one, as plain text."""
    lines = [
        f"{'':10s} {'paper: avg':>11s} {'STD':>8s} {'95%CI':>7s} | "
        f"{'measured: avg':>14s} {'STD':>8s} {'95%CI':>7s}  {'avg over seeds':>18s}  extra",
    ]
    for row in ROWS:
        p = PAPER_TABLE1[row]
        m = result.rows[row]
        mean, sd = m["over_seeds"]["mean_steps"]
        extra = [f"mode={m['mode']}"]
        if "capped" in m:
            extra.append(f"capped={m['capped']}")
        if "greedy_trap_states" in m:
            extra.append(f"greedy traps={m['greedy_trap_states']}")
        lines.append(
            f"{row:10s} {p['mean_steps']:11.2f} {p['std']:8.2f} {p['ci95']:7.2f} | "
            f"{m['mean_steps']:14.2f} {m['std']:8.2f} {m['ci95']:7.2f}  "
            f"{mean:9.2f} ± {sd:6.2f}  {' '.join(extra)}"
        )
        for mode in SELECTIONS:
            if mode not in m:
                continue
            g = m[mode]
            gm, gsd = g["over_seeds"]["mean_steps"]
            lines.append(
                f"{'  ' + mode:15s} {'':6s} {'':8s} {'':7s} | "
                f"{g['mean_steps']:14.2f} {g['std']:8.2f} {g['ci95']:7.2f}  "
                f"{gm:9.2f} ± {gsd:6.2f}  capped={g['capped']}"
            )
    info = result.dataset
    lines.append(
        f"demonstrations: {info['episodes']} episodes, {info['frames']} actions, "
        f"coverage {100 * info['coverage']:.1f}% of the cells; "
        f"{result.config.seeds} seeds x {result.config.n_test} test starts, "
        f"step cap {result.config.max_steps}"
    )
    return "\n".join(lines)
