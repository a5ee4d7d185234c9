"""Policy rollouts in simulation: ``evaluate_policy`` in the style of Stable-Baselines3.

Episode *i* of a run with seed *S* gets its own random streams from
``numpy.random.SeedSequence(S).spawn(n)[i]`` (the env reset seed and the
policy's tie-breaking generator), so the outcome of every episode, and hence
the whole result, does not depend on how many worker processes ran it.

The environment is given as an id (``dock-forward``, ``dock-backward``,
``gridworld`` or a registered gymnasium id) or as a picklable zero-argument
factory; each chunk of consecutive episodes builds it once and resets it per
episode.

>>> EnvSpec.resolve("dock-forward").env_id
'dockrl/DockForward-v0'
>>> [s.generate_state(1)[0] for s in episode_seeds(3, 2)] == [
...     s.generate_state(1)[0] for s in episode_seeds(3, 4)[:2]]
True
"""

from __future__ import annotations

import importlib
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.outcome import OUTCOMES, episode_outcome
from dockrl.evaluation.metrics import step_stats, wilson_interval
from dockrl.evaluation.tasks.registry import TASKS, task_for_gym_id, task_ids
from dockrl.executors import Executor, using_executor
from dockrl.io.jsonio import iter_json_lines
from dockrl.progress import Progress, Tally
from dockrl.training.selection import check_selection, select_action

#: Modules whose import registers the dockrl gymnasium ids.
_REGISTERING_MODULES = ("dockrl.evaluation.tasks.registration",)

#: How an evaluated episode ends (``info["outcome"]``), the one list of them.


class ActingPolicy(Protocol):
    """What a rollout needs of a policy (``dockrl.training.policy.Policy`` fits)."""

    def act(
        self,
        state: NDArray[np.floating[Any]],
        *,
        greedy: bool = True,
        rng: np.random.Generator | None = None,
    ) -> int: ...


@dataclass(frozen=True)
class EnvSpec:
    """A picklable environment factory: a gymnasium id and its keyword arguments."""

    env_id: str
    kwargs: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def resolve(cls, env: str, **kwargs: Any) -> EnvSpec:
        """Map a CLI short name (``dock-forward``) or a gymnasium id to a spec."""
        task = TASKS.get(env)
        return cls(task.gym_id if task is not None else env, dict(kwargs))

    def __call__(self) -> Any:
        import gymnasium

        for module in _REGISTERING_MODULES:
            try:
                importlib.import_module(module)
            except ModuleNotFoundError as err:  # pragma: no cover - partial build
                if err.name != module:
                    raise
        try:
            return gymnasium.make(self.env_id, **self.kwargs)
        except gymnasium.error.Error as err:
            known = ", ".join(task_ids())
            msg = f"env: {self.env_id}: cannot make it ({err}); known: {known}"
            raise EvaluationError(msg) from err


@dataclass
class EpisodeRecord:
    """One evaluated episode: outcome, step count and the trajectory.

    ``true_poses`` and ``perceived`` have one row per visited state (steps + 1
    rows: the start and the state after every action); ``actions`` holds the
    action names, one per step.
    """

    index: int
    seed: int
    outcome: str
    steps: int
    start: list[float]
    true_poses: list[list[float]] = field(default_factory=list)
    perceived: list[list[float | None]] = field(default_factory=list)
    actions: list[str] = field(default_factory=list)
    abort_reason: str | None = None
    #: Perceived poses (x, y, yaw) reconstructed from ``perceived`` (filled by
    #: ``dockrl.pipeline.stages.evaluate``; the grid world perceives its true cell).
    perceived_poses: list[list[float | None]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "seed": self.seed,
            "outcome": self.outcome,
            "abort_reason": self.abort_reason,
            "steps": self.steps,
            "start": self.start,
            "true_poses": self.true_poses,
            "perceived": self.perceived,
            "actions": self.actions,
            "perceived_poses": self.perceived_poses,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeRecord:
        return cls(**data)


@dataclass
class EvaluationResult:
    """Outcome counts, step statistics on success and per-episode records."""

    episodes: list[EpisodeRecord]
    env_id: str = ""

    @property
    def n_episodes(self) -> int:
        return len(self.episodes)

    def count(self, outcome: str) -> int:
        """Number of episodes that ended with ``outcome``."""
        return sum(1 for e in self.episodes if e.outcome == outcome)

    @property
    def success_steps(self) -> list[int]:
        return [e.steps for e in self.episodes if e.outcome == "success"]

    def summary(self) -> dict[str, Any]:
        """The JSON summary (keys of ``dockrl evaluate --json``).

        ``*_ci`` are 95% Wilson intervals of the rates; ``ci95_steps_success``
        is the half-width of the 95% CI of the mean steps on success.
        """
        n = self.n_episodes
        out: dict[str, Any] = {"env": self.env_id, "episodes": n}
        for name in OUTCOMES:
            k = self.count(name)
            out[name] = k
            out[f"{name}_rate"] = k / n if n else math.nan
            out[f"{name}_ci"] = list(wilson_interval(k, n))
        reasons: dict[str, int] = {}
        for e in self.episodes:
            if e.outcome == "aborted":
                key = e.abort_reason or "unknown"
                reasons[key] = reasons.get(key, 0) + 1
        out["abort_reasons"] = dict(sorted(reasons.items()))
        stats = step_stats(self.success_steps)
        out["mean_steps_success"] = stats.mean
        out["std_steps_success"] = stats.std
        out["ci95_steps_success"] = stats.ci95
        return out

    def save_trajectories(self, path: str | Path) -> Path:
        """Write one JSON object per episode (JSON lines); NaN is written as null."""
        target = Path(path)
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            with target.open("w", encoding="utf-8") as fh:
                for ep in self.episodes:
                    fh.write(json.dumps(ep.to_dict()) + "\n")
        except OSError as err:
            msg = f"{target}: cannot write trajectories: {err.strerror}"
            raise EvaluationError(msg) from err
        return target


def load_trajectories(path: str | Path) -> list[EpisodeRecord]:
    """Read what :meth:`EvaluationResult.save_trajectories` wrote."""
    source = Path(path)
    records = []
    for lineno, value in iter_json_lines(source, EvaluationError, "trajectories file"):
        try:
            records.append(EpisodeRecord.from_dict(value))
        except (TypeError, AttributeError) as err:
            msg = f"{source}: line {lineno}: not an episode record ({err})"
            raise EvaluationError(msg) from err
    return records


def episode_seeds(seed: int | None, n: int) -> list[np.random.SeedSequence]:
    """Per-episode seed sequences; episode i's depends only on (seed, i)."""
    return list(np.random.SeedSequence(seed).spawn(n))


def child_sequence(root: np.random.SeedSequence, i: int) -> np.random.SeedSequence:
    """Child ``i`` of ``root`` (what a fresh ``root.spawn(i + 1)[i]`` gives), statelessly.

    ``SeedSequence.spawn`` counts the children it has handed out, so calling it
    twice gives different children; this depends on ``(root, i)`` only.

    >>> root = np.random.SeedSequence(5)
    >>> child = child_sequence(root, 1)
    >>> child.spawn_key == root.spawn(2)[1].spawn_key == child_sequence(root, 1).spawn_key
    True
    """
    return np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, i))


def _floats(values: Iterable[Any]) -> list[float | None]:
    out: list[float | None] = []
    for v in np.asarray(values, dtype=np.float64).reshape(-1):
        out.append(None if math.isnan(v) else float(v))
    return out


def _pose(info: dict[str, Any], obs: Any) -> list[float]:
    pose = info.get("true_pose")
    if pose is None:  # grid world: the observation is the true cell
        pose = obs
    return [float(v) for v in np.asarray(pose, dtype=np.float64).reshape(-1)]


def _identity(obs: Any) -> Any:
    return obs


def _state_fn(env: Any) -> Callable[[Any], Any]:
    """How an observation of ``env`` becomes the state a policy was trained on.

    An env may define ``to_state(obs)`` (the backward docking env turns its
    ``absent_value`` sentinel into NaN, the dataset's absent convention).
    """
    fn = getattr(env.unwrapped, "to_state", None)
    if callable(fn):
        return fn  # type: ignore[no-any-return]
    return _identity


def observation_to_state(env: Any, obs: Any) -> NDArray[np.float64]:
    """The state a policy sees for observation ``obs`` of ``env``."""
    return np.asarray(_state_fn(env)(obs), dtype=np.float64)


def _action_names(env: Any) -> list[str] | None:
    names = getattr(env.unwrapped, "action_names", None)
    return list(names) if names is not None else None


def run_episode(
    env: Any,
    policy: ActingPolicy,
    index: int,
    seed_seq: np.random.SeedSequence,
    *,
    start: Sequence[float] | None = None,
    max_steps: int | None = None,
    record_trajectory: bool = True,
    selection: str = "greedy-random",
) -> EpisodeRecord:
    """Roll out one episode; the env's reset seed and the policy's generator
    both come from ``seed_seq``. The policy sees the dataset's state
    convention (NaN for an absent marker, see :func:`observation_to_state`)."""
    env_seed, policy_seed = (int(s) for s in seed_seq.generate_state(2))
    rng = np.random.default_rng(policy_seed)
    spec = getattr(env, "spec", None)
    task = task_for_gym_id(getattr(spec, "id", None) or "")
    key = task.start_option if task is not None else "pose"
    options = {key: list(start)} if start is not None else None
    obs, info = env.reset(seed=env_seed, options=options)
    to_state = _state_fn(env)
    env_names = _action_names(env)
    pol_names = getattr(policy, "action_names", None)
    remap: list[int] | None = None
    if env_names is not None and pol_names is not None and list(pol_names) != env_names:
        missing = [a for a in pol_names if a not in env_names]
        if missing:
            msg = f"policy: action_names: {missing} are not actions of the env ({env_names})"
            raise EvaluationError(msg)
        remap = [env_names.index(a) for a in pol_names]
    names = env_names if env_names is not None else (list(pol_names) if pol_names else None)
    record = EpisodeRecord(
        index=index, seed=env_seed, outcome="aborted", steps=0, start=_pose(info, obs)
    )
    if record_trajectory:
        record.true_poses.append(record.start)
        record.perceived.append(_floats(to_state(obs)))
    steps = 0
    while True:
        state = np.asarray(to_state(obs), dtype=np.float64)
        a = select_action(policy, state, selection, rng)
        env_a = remap[a] if remap is not None else a
        obs, _reward, terminated, truncated, info = env.step(env_a)
        steps += 1
        if record_trajectory:
            record.actions.append(names[env_a] if names else str(env_a))
            record.true_poses.append(_pose(info, obs))
            record.perceived.append(_floats(to_state(obs)))
        if terminated or truncated:
            record.outcome, record.abort_reason = episode_outcome(terminated, truncated, info)
            break
        if max_steps is not None and steps >= max_steps:
            record.outcome, record.abort_reason = "aborted", "max_steps"
            break
    record.steps = steps
    return record


# --- batches of episodes for an executor -------------------------------------------
@dataclass(frozen=True)
class EpisodeChunk:
    """A self-contained batch of consecutive episodes (one env, built in the worker)."""

    factory: Callable[[], Any]
    policy: ActingPolicy
    items: list[tuple[int, np.random.SeedSequence, Sequence[float] | None]]
    max_steps: int | None
    record: bool
    selection: str


def run_chunk(chunk: EpisodeChunk) -> list[EpisodeRecord]:
    """Run one :class:`EpisodeChunk` in a fresh env (module level: picklable)."""
    env = chunk.factory()
    try:
        return [
            run_episode(
                env,
                chunk.policy,
                index,
                seed_seq,
                start=start,
                max_steps=chunk.max_steps,
                record_trajectory=chunk.record,
                selection=chunk.selection,
            )
            for index, seed_seq, start in chunk.items
        ]
    finally:
        env.close()


#: Episodes per chunk at most: in-process (``workers=1``) progress then comes every
#: few episodes, and a chunk's env is built once for them.
MAX_CHUNK = 10


def chunk_size(n_episodes: int, workers: int) -> int:
    """Episodes per :class:`EpisodeChunk`: a few chunks per worker, at most :data:`MAX_CHUNK`.

    >>> chunk_size(100, 1), chunk_size(100, 2), chunk_size(3, 4)
    (10, 10, 1)
    """
    return max(1, min(MAX_CHUNK, math.ceil(n_episodes / (4 * workers))))


def evaluate_policy(
    policy: ActingPolicy,
    env: str | Callable[[], Any],
    n_eval_episodes: int,
    *,
    seed: int | None,
    workers: int = 1,
    starts: Sequence[Sequence[float]] | None = None,
    record_trajectories: bool = True,
    max_steps: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    progress: Progress | None = None,
    selection: str = "greedy-random",
    executor: Executor | None = None,
) -> EvaluationResult:
    """Evaluate ``policy`` for ``n_eval_episodes`` episodes.

    ``selection`` (:data:`SELECTIONS`, see :func:`select_action`): by
    default the arg-max with ties broken at random, so the policy acts on
    what it learnt and randomly where it learnt nothing, as the paper
    describes its tests.

    ``env`` is a task id (:mod:`dockrl.evaluation.tasks.registry`), a gymnasium id or a
    picklable factory;
    ``env_kwargs`` go to ``gymnasium.make`` for ids. ``starts`` (one pose per
    episode, cycled when shorter) fixes the start poses, passed to
    ``env.reset(options={"pose": ...})``. Episodes run in chunks of
    consecutive episodes (:func:`chunk_size`) on ``executor``
    (:mod:`dockrl.executors`; default a local pool of ``workers``
    processes, in-process for 1; policy and factory must pickle for more);
    the result is identical whatever the executor and the worker count.
    ``progress`` gets an ``("evaluate", "episodes")`` event in this process
    for each finished episode, in episode order, with its
    :class:`EpisodeRecord` as ``item``.
    """
    if n_eval_episodes < 0:
        msg = f"evaluate_policy: n_eval_episodes: must be >= 0, got {n_eval_episodes}"
        raise EvaluationError(msg)
    if workers < 1:
        msg = f"evaluate_policy: workers: must be >= 1, got {workers}"
        raise EvaluationError(msg)
    check_selection(selection, "evaluate_policy: selection")
    if starts is not None and len(starts) == 0:
        msg = "evaluate_policy: starts: empty list of start poses"
        raise EvaluationError(msg)
    if isinstance(env, str):
        factory: Callable[[], Any] = EnvSpec.resolve(env, **(env_kwargs or {}))
        env_id = factory.env_id  # type: ignore[attr-defined]
    else:
        factory = env
        env_id = str(getattr(env, "env_id", getattr(env, "__name__", type(env).__name__)))
    seqs = episode_seeds(seed, n_eval_episodes)
    start_of = [
        list(starts[i % len(starts)]) if starts is not None else None
        for i in range(n_eval_episodes)
    ]
    records: list[EpisodeRecord] = []
    episodes = Tally(progress, "evaluate", "episodes", total=n_eval_episodes)
    with using_executor(executor, workers=min(workers, max(1, n_eval_episodes))) as ex:
        size = chunk_size(n_eval_episodes, ex.workers)
        chunks = [
            EpisodeChunk(
                factory,
                policy,
                [(i, seqs[i], start_of[i]) for i in range(lo, min(lo + size, n_eval_episodes))],
                max_steps,
                record_trajectories,
                selection,
            )
            for lo in range(0, n_eval_episodes, size)
        ]
        for chunk_records in ex.imap(run_chunk, chunks):
            for rec in chunk_records:
                records.append(rec)
                episodes.advance(message=f"episode {rec.index}: {rec.outcome}", item=rec)
    return EvaluationResult(records, env_id=env_id)
