"""Run a trained policy on your robot: the small API outside the pipeline.

A policy directory (``dockrl train --out DIR``) is all a robot's control
loop needs; this module loads it with numpy alone (no pybullet, no torch,
no gymnasium, no video or dataset libraries)::

    from dockrl.training.runtime import load

    policy = load("policy")            # the directory dockrl train wrote
    policy.state_names                 # ('d', 'phi', 'alpha'): the spec's variables, in order
    policy.actions                     # ('F', 'B', 'L', 'R', 'TL', 'TR')
    label = policy.act([30.0, 0.4, -0.1])       # continuous state -> action label
    label = policy.act({"d": 30.0, "phi": 0.4, "alpha": -0.1})   # or by name

``act`` discretizes the state with the spec stored in the policy and picks
the action greedily (largest net activation, ties to the lowest index, so
the same state always gives the same label). NaN marks an absent component
where the spec allows it (``absent = true``). :meth:`RuntimePolicy.unlearnt`
tells whether the policy has learnt nothing at a state (all action values
equal: ``act`` falls back to the first action there), which is where
``dockrl refine`` asks for a take-over.

Errors are :class:`~dockrl.errors.PolicyError` with one line naming the
directory or the state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import PolicyError
from dockrl.training.policy import Policy

__all__ = ["RuntimePolicy", "load"]

State = Sequence[float] | Mapping[str, float] | NDArray[np.floating]


@dataclass(frozen=True)
class RuntimePolicy:
    """A loaded policy: continuous state in, action label out."""

    policy: Policy
    directory: Path

    @property
    def state_names(self) -> tuple[str, ...]:
        """The state components ``act`` expects, in order (the spec's variables)."""
        return tuple(self.policy.discretizer.names)

    @property
    def actions(self) -> tuple[str, ...]:
        """The action labels ``act`` returns, in the policy's index order."""
        return tuple(self.policy.action_names)

    def vector(self, state: State) -> NDArray[np.float64]:
        """``state`` as the ``(n,)`` float vector of :attr:`state_names`."""
        names = self.state_names
        if isinstance(state, Mapping):
            missing = [n for n in names if n not in state]
            if missing:
                msg = f"{self.directory}: state: missing {missing} (need {list(names)})"
                raise PolicyError(msg)
            values = [state[n] for n in names]
        else:
            values = list(np.asarray(state, dtype=np.float64).reshape(-1))
        arr = np.asarray(values, dtype=np.float64)
        if arr.shape != (len(names),):
            msg = f"{self.directory}: state: {arr.size} values for {len(names)} {list(names)}"
            raise PolicyError(msg)
        return arr

    def act(self, state: State) -> str:
        """The action label the policy takes at a continuous ``state``."""
        return self.actions[self.policy.act(self.vector(state), greedy=True)]

    def q_values(self, state: State) -> dict[str, float]:
        """Net activation of every action at ``state`` (label -> value)."""
        q = self.policy.q_values(self.vector(state))
        return {a: float(v) for a, v in zip(self.actions, q, strict=True)}

    def unlearnt(self, state: State) -> bool:
        """Whether every action has the same value at ``state`` (nothing learnt there)."""
        q = np.asarray(self.policy.q_values(self.vector(state)), dtype=np.float64)
        return bool(np.all(q == q[0]))


def load(directory: str | Path) -> RuntimePolicy:
    """Load the policy directory ``dockrl train`` wrote (``config.json``, ``weights.npz``)."""
    root = Path(directory)
    return RuntimePolicy(Policy.load(root), root)
