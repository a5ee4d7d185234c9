"""The policy artifact: a directory with ``config.json`` and ``weights.npz``.

``config.json`` holds everything needed to act again: the discretizer spec
dict, the action names, the algorithm (``sarsa`` | ``sarsa-lambda`` |
``bc``), the state activation, the hyperparameters, how it was trained and
the source dataset (path and revision or content hash). ``weights.npz``
holds ``weights`` ``(n_actions, n_states)`` float64 (for ``bc`` the teacher
action counts).

:meth:`Policy.act` takes the *continuous* state, discretizes it with the
stored spec and picks an action: greedily (largest net activation ``h``,
ties to the lowest action index, so greedy acting is deterministic and
ignores ``rng``) or by the softmax of Eq. 3 (``greedy=False``; draws from
``rng``, or from a generator owned by the policy when ``rng`` is None).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.errors import DockrlError, PolicyError
from dockrl.io.jsonio import read_json
from dockrl.io.outputs import refuse_existing
from dockrl.training.activation import Activation, activation_from_dict
from dockrl.training.baselines import TabularBC
from dockrl.training.hyperparameters import BETA, EPSILON, GAMMA, LAMBDA
from dockrl.training.sarsa import SupervisedSarsa
from dockrl.training.sarsa_lambda import SarsaLambda
from dockrl.training.selection import select_actions

FORMAT = "dockrl.policy"
FORMAT_VERSION = 1
CONFIG = "config.json"
#: most discrete states whose q-values a policy memoizes (Policy.q_values)
Q_CACHE = 1 << 16
WEIGHTS = "weights.npz"


class Model(Protocol):
    """What a policy needs of a learner (SupervisedSarsa, SarsaLambda, TabularBC)."""

    algorithm: str
    weights: NDArray[np.float64]
    n_actions: int

    def q_values(self, bins: ArrayLike) -> NDArray[np.float64]: ...

    def act(
        self, bins: ArrayLike, greedy: bool = True, rng: np.random.Generator | None = None
    ) -> int: ...

    def hyperparameters(self) -> dict[str, Any]: ...


def _sarsa_args(
    cfg: dict[str, Any], weights: NDArray[np.float64]
) -> tuple[tuple[int, int, Activation, float, float, float, NDArray[np.float64]], dict[str, Any]]:
    """Positional arguments shared by the SARSA learners, and the hyperparameters."""
    act = activation_from_dict(cfg["activation"])
    hp = cfg.get("hyperparameters", {})
    args = (
        act.n_states,
        int(weights.shape[0]),
        act,
        float(hp.get("gamma", GAMMA)),
        float(hp.get("epsilon", EPSILON)),
        float(hp.get("beta", BETA)),
        weights,
    )
    return args, hp


def _build_sarsa(cfg: dict[str, Any], weights: NDArray[np.float64]) -> Model:
    args, _ = _sarsa_args(cfg, weights)
    return SupervisedSarsa(*args)


def _build_sarsa_lambda(cfg: dict[str, Any], weights: NDArray[np.float64]) -> Model:
    args, hp = _sarsa_args(cfg, weights)
    return SarsaLambda(*args, lam=hp.get("lambda", LAMBDA), trace_tol=hp.get("trace_tol", 1e-6))


def _build_bc(cfg: dict[str, Any], weights: NDArray[np.float64]) -> Model:
    return TabularBC(cfg["shape"], weights.shape[0], weights)


#: algorithm name -> builder from (config, weights)
BUILDERS = {"sarsa": _build_sarsa, "sarsa-lambda": _build_sarsa_lambda, "bc": _build_bc}


@dataclass
class Policy:
    """A trained policy bound to its discretizer spec and action names."""

    model: Model
    discretizer_spec: dict[str, Any]
    action_names: list[str]
    training: dict[str, Any] = field(default_factory=dict)
    source: dict[str, Any] = field(default_factory=dict)
    _discretizer: Any = field(default=None, init=False, repr=False)
    _rng: np.random.Generator | None = field(default=None, init=False, repr=False)
    #: q-values per discrete state (bins tuple), for the weights they were computed from
    _q_cache: dict[tuple[int, ...], NDArray[np.float64]] = field(
        default_factory=dict, init=False, repr=False
    )
    _q_weights: Any = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if len(self.action_names) != self.model.n_actions:
            msg = (
                f"policy: actions: {len(self.action_names)} names for "
                f"{self.model.n_actions} action units"
            )
            raise PolicyError(msg)

    @property
    def algorithm(self) -> str:
        return self.model.algorithm

    @property
    def discretizer(self) -> Any:
        """The :class:`dockrl.datasets.spec.discretizer.Discretizer` of the stored spec."""
        if self._discretizer is None:
            from dockrl.datasets.spec.discretizer import Discretizer

            self._discretizer = Discretizer.from_dict(self.discretizer_spec, "policy")
        return self._discretizer

    @property
    def weights(self) -> NDArray[np.float64]:
        return self.model.weights

    def bins(self, state: ArrayLike) -> NDArray[np.int64]:
        """Discretize one continuous state (NaN = absent where the spec allows it)."""
        try:
            out: NDArray[np.int64] = self.discretizer.digitize(np.asarray(state, dtype=np.float64))
        except DockrlError as err:
            msg = f"policy: state: {err}"
            raise PolicyError(msg) from err
        return out

    def q_values(self, state: ArrayLike) -> NDArray[np.float64]:
        """Net activations of the action units at a continuous state ``(n,)`` (read-only).

        Memoized per discrete state (a rollout revisits its states): the
        weights are frozen once wrapped in a policy; replacing the model's
        weights array clears the memo. At most :data:`Q_CACHE` states are kept.
        """
        arr = state if type(state) is np.ndarray else np.asarray(state, dtype=np.float64)
        if arr.ndim != 1:
            return self.model.q_values(self.bins(arr))
        try:
            key = self.discretizer.digitize_one(arr)
        except DockrlError as err:
            msg = f"policy: state: {err}"
            raise PolicyError(msg) from err
        if self._q_weights is not self.model.weights or len(self._q_cache) >= Q_CACHE:
            self._q_cache.clear()
            self._q_weights = self.model.weights
        q = self._q_cache.get(key)
        if q is None:
            q = np.array(self.model.q_values(np.array(key, dtype=np.int64)), dtype=np.float64)
            q.setflags(write=False)
            self._q_cache[key] = q
        return q

    def act_bins(
        self, bins: ArrayLike, *, greedy: bool = True, rng: np.random.Generator | None = None
    ) -> int:
        """Action index for discretized bins ``(n,)``."""
        if not greedy and rng is None:
            if self._rng is None:
                self._rng = np.random.default_rng()
            rng = self._rng
        return self.model.act(bins, greedy=greedy, rng=rng)

    def act(
        self,
        state: NDArray[np.floating[Any]] | ArrayLike,
        *,
        greedy: bool = True,
        rng: np.random.Generator | None = None,
    ) -> int:
        """Action index for one continuous state ``(n,)``."""
        return self.act_bins(self.bins(state), greedy=greedy, rng=rng)

    def act_batch(
        self, states: ArrayLike, *, greedy: bool = True, rng: np.random.Generator | None = None
    ) -> NDArray[np.int64]:
        """Actions for continuous states ``(B, n)`` (SARSA models vectorized)."""
        bins = self.bins(states)
        if isinstance(self.model, SupervisedSarsa):
            h = self.model.q_batch(bins)
            gen = rng if rng is not None or greedy else np.random.default_rng()
            return select_actions(h, greedy=greedy, beta=self.model.beta, rng=gen)
        return np.array([self.act_bins(b, greedy=greedy, rng=rng) for b in bins], dtype=np.int64)

    # --- persistence ----------------------------------------------------------
    def config(self) -> dict[str, Any]:
        """The ``config.json`` content."""
        activation = getattr(self.model, "activation", None)
        return {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "algorithm": self.model.algorithm,
            "discretizer": self.discretizer_spec,
            "actions": list(self.action_names),
            "shape": list(_model_shape(self.model)),
            "activation": activation.to_dict() if activation is not None else None,
            "hyperparameters": self.model.hyperparameters(),
            "training": self.training,
            "source": self.source,
        }

    def save(self, directory: str | Path, *, overwrite: bool = False) -> Path:
        """Write ``config.json`` and ``weights.npz`` into ``directory`` (created).

        A non-empty ``directory`` is refused
        (:class:`~dockrl.errors.OutputExistsError`) unless ``overwrite``.
        """
        out = refuse_existing(directory, overwrite)
        try:
            out.mkdir(parents=True, exist_ok=True)
            text = json.dumps(_jsonable(self.config()), indent=2, sort_keys=True)
            (out / CONFIG).write_text(text + "\n", encoding="utf-8")
            np.savez_compressed(out / WEIGHTS, weights=self.model.weights)
        except OSError as err:
            msg = f"{out}: cannot write policy: {err}"
            raise PolicyError(msg) from err
        return out

    @classmethod
    def load(cls, directory: str | Path) -> Policy:
        """Read a policy written by :meth:`save`."""
        root = Path(directory)
        cfg_path = root / CONFIG
        cfg = read_json(cfg_path, PolicyError, "policy config", hint="not a policy directory?")
        if not isinstance(cfg, dict) or cfg.get("format") != FORMAT:
            msg = f"{cfg_path}: format: expected {FORMAT!r}"
            raise PolicyError(msg)
        if cfg.get("version") != FORMAT_VERSION:
            msg = f"{cfg_path}: version: expected {FORMAT_VERSION}, got {cfg.get('version')!r}"
            raise PolicyError(msg)
        builder = BUILDERS.get(cfg.get("algorithm", ""))
        if builder is None:
            got = cfg.get("algorithm")
            msg = f"{cfg_path}: algorithm: expected one of {sorted(BUILDERS)}, got {got!r}"
            raise PolicyError(msg)
        w_path = root / WEIGHTS
        try:
            with np.load(w_path) as npz:
                weights = np.asarray(npz["weights"], dtype=np.float64)
        except (OSError, KeyError, ValueError) as err:
            msg = f"{w_path}: weights: cannot read: {err}"
            raise PolicyError(msg) from err
        for key in ("discretizer", "actions", "shape"):
            if key not in cfg:
                msg = f"{cfg_path}: {key}: missing"
                raise PolicyError(msg)
        n_states = math.prod(int(v) for v in cfg["shape"])
        if weights.ndim != 2 or weights.shape[1] != n_states:
            msg = f"{w_path}: weights: shape {weights.shape} does not fit {n_states} states"
            raise PolicyError(msg)
        try:
            model = builder(cfg, weights)
        except (DockrlError, KeyError, TypeError) as err:
            msg = f"{cfg_path}: {err}"
            raise PolicyError(msg) from err
        return cls(
            model,
            dict(cfg["discretizer"]),
            list(cfg["actions"]),
            dict(cfg.get("training", {})),
            dict(cfg.get("source", {})),
        )


def _model_shape(model: Model) -> tuple[int, ...]:
    activation = getattr(model, "activation", None)
    shape: tuple[int, ...] = activation.shape if activation is not None else model.shape  # type: ignore[attr-defined]
    return shape


def _jsonable(obj: Any) -> Any:
    """Make numpy scalars and tuples JSON-friendly (recursively).

    >>> _jsonable({"a": (np.int64(1), np.float64(0.5))})
    {'a': [1, 0.5]}
    """
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
