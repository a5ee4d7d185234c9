"""State activation vectors: single (one-hot, Eq. 2) and Gaussian (Eq. 8).

An activation maps the discretized state (one bin per variable) to a sparse
activation vector over the flattened state space (row-major, as
:meth:`Discretizer.transform` numbers states): ``sparse(bins)`` returns the
active state indices and their activations, which sum to 1.

The Gaussian is truncated at ``radius`` standard deviations (an ellipsoid in
cell units, ``sum((o_d / sigma_d)**2) <= radius**2``) and renormalized
exactly over the cells that remain after clipping at the grid borders, so
one activation costs O(kernel), not O(states). ``radius=None`` keeps the
full Gaussian (the brute-force Eq. 8). An "absent" value of a variable
(``absent_bin``) is a value of its own: when a variable is absent its
activation is a delta at the absent bin; otherwise the Gaussian covers only
the regular bins of that variable.

>>> g = GaussianActivation((5, 5), sigma=0.85)
>>> idx, w = g.sparse([2, 2])
>>> round(float(w.sum()), 12), int(idx[np.argmax(w)])
(1.0, 12)
>>> SingleActivation((5, 5)).sparse([2, 3])
(array([13]), array([1.]))
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.errors import TrainingError
from dockrl.training.hyperparameters import RADIUS, SIGMA

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


class Activation(Protocol):
    """What the learners need from a state activation."""

    shape: tuple[int, ...]

    @property
    def n_states(self) -> int: ...

    def sparse(self, bins: ArrayLike) -> tuple[IntArray, FloatArray]: ...

    def sparse_batch(self, bins: ArrayLike) -> tuple[IntArray, FloatArray]: ...

    def to_dict(self) -> dict[str, Any]: ...


def _check_shape(shape: Sequence[int]) -> tuple[int, ...]:
    out = tuple(int(v) for v in shape)
    if not out or any(v < 1 for v in out):
        msg = f"activation: shape: need at least one variable with >= 1 value, got {out}"
        raise TrainingError(msg)
    return out


def _strides(shape: tuple[int, ...]) -> IntArray:
    """Row-major strides of a state grid.

    >>> _strides((3, 4, 5)).tolist()
    [20, 5, 1]
    """
    strides = np.ones(len(shape), dtype=np.int64)
    for d in range(len(shape) - 2, -1, -1):
        strides[d] = strides[d + 1] * shape[d + 1]
    return strides


def _check_bins(bins: ArrayLike, shape: tuple[int, ...]) -> IntArray:
    arr = np.asarray(bins)
    if arr.shape[-1:] != (len(shape),):
        msg = f"activation: bins: expected last dimension {len(shape)}, got shape {arr.shape}"
        raise TrainingError(msg)
    if not np.issubdtype(arr.dtype, np.integer):
        msg = f"activation: bins: expected integer bins, got dtype {arr.dtype}"
        raise TrainingError(msg)
    arr = arr.astype(np.int64, copy=False)
    if arr.size and (np.any(arr < 0) or np.any(arr >= np.asarray(shape))):
        msg = f"activation: bins: values outside the grid {shape}"
        raise TrainingError(msg)
    return arr


class SingleActivation:
    """One-hot activation of the visited state (Eq. 2: ``h_i = W[i, l*]``)."""

    kind = "single"

    def __init__(self, shape: Sequence[int]) -> None:
        self.shape = _check_shape(shape)
        self._strides = _strides(self.shape)

    @property
    def n_states(self) -> int:
        return int(np.prod(self.shape))

    def sparse(self, bins: ArrayLike) -> tuple[IntArray, FloatArray]:
        """Active state index and activation 1.0 for one state."""
        arr = _check_bins(bins, self.shape)
        return np.array([int(arr @ self._strides)], dtype=np.int64), np.ones(1)

    def sparse_batch(self, bins: ArrayLike) -> tuple[IntArray, FloatArray]:
        """``(B, 1)`` indices and activations for a batch of states ``(B, n)``."""
        arr = _check_bins(bins, self.shape)
        idx = (arr @ self._strides).reshape(-1, 1)
        return idx, np.ones(idx.shape)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "shape": list(self.shape)}


class GaussianActivation:
    """Normalized Gaussian over the state grid centred on the visited state (Eq. 8).

    ``sigma`` is in cell units, one value or one per variable (0 means no
    spread along that variable). ``radius`` truncates the kernel at
    ``radius`` standard deviations (``None``: the full Gaussian).
    ``absent_bin`` gives, per variable, the index of its "absent" value or
    None.
    """

    kind = "gaussian"

    def __init__(
        self,
        shape: Sequence[int],
        sigma: float | Sequence[float] = SIGMA,
        radius: float | None = RADIUS,
        absent_bin: Sequence[int | None] | None = None,
    ) -> None:
        self.shape = _check_shape(shape)
        n = len(self.shape)
        raw = np.asarray(sigma, dtype=np.float64)
        if (
            raw.ndim > 1
            or raw.size not in (1, n)
            or not np.all(np.isfinite(raw))
            or np.any(raw < 0)
        ):
            msg = f"activation: sigma: need {n} finite values >= 0, got {sigma!r}"
            raise TrainingError(msg)
        sig = np.broadcast_to(raw, (n,)).copy()
        if radius is not None and not (math.isfinite(radius) and radius > 0):
            msg = f"activation: radius: need a finite value > 0 or None, got {radius!r}"
            raise TrainingError(msg)
        absent = list(absent_bin) if absent_bin is not None else [None] * n
        if len(absent) != n:
            msg = f"activation: absent_bin: need {n} entries, got {len(absent)}"
            raise TrainingError(msg)
        for d, a in enumerate(absent):
            if a is not None and not 0 <= int(a) < self.shape[d]:
                msg = f"activation: absent_bin[{d}]: {a} outside 0..{self.shape[d] - 1}"
                raise TrainingError(msg)
        self.sigma = sig
        self.radius = radius
        self.absent_bin: tuple[int | None, ...] = tuple(
            None if a is None else int(a) for a in absent
        )
        self._strides = _strides(self.shape)
        self._shape_arr = np.asarray(self.shape, dtype=np.int64)
        self.offsets, self.kernel = self._kernel()
        self._absent_arr = np.array([-1 if a is None else a for a in self.absent_bin])
        self._has_absent = any(a is not None for a in self.absent_bin)

    @property
    def n_states(self) -> int:
        return int(np.prod(self.shape))

    def _kernel(self) -> tuple[IntArray, FloatArray]:
        """Integer offsets inside the truncation ellipsoid and their weights."""
        ranges = []
        for d, s in enumerate(self.sigma):
            full = self.shape[d] - 1
            reach = full if self.radius is None else min(full, math.floor(self.radius * s))
            ranges.append(range(-reach, reach + 1) if s > 0 else range(1))
        offsets = np.array(list(itertools.product(*ranges)), dtype=np.int64)
        safe = np.where(self.sigma > 0, self.sigma, 1.0)
        z2 = ((offsets / safe) ** 2).sum(axis=1)
        if self.radius is not None:
            keep = z2 <= self.radius**2 + 1e-12
            offsets, z2 = offsets[keep], z2[keep]
        return offsets, np.exp(-0.5 * z2)

    def _valid(self, centre: IntArray, targets: IntArray) -> NDArray[np.bool_]:
        """Mask of kernel targets inside the grid and consistent with absence."""
        ok = np.all((targets >= 0) & (targets < self._shape_arr), axis=-1)
        if self._has_absent:
            for d, a in enumerate(self.absent_bin):
                if a is None:
                    continue
                # centre (n,) with targets (K, n), or (B, 1, n) with (B, K, n):
                # c broadcasts against t as () / (B, 1) against (K,) / (B, K)
                c = centre[..., d]
                t = targets[..., d]
                # absent centre: delta along d; present centre: regular bins only
                ok &= np.where(c == a, t == a, t != a)
        out: NDArray[np.bool_] = ok
        return out

    def sparse(self, bins: ArrayLike) -> tuple[IntArray, FloatArray]:
        """Active state indices and activations (summing to 1) for one state."""
        centre = _check_bins(bins, self.shape).reshape(-1)
        targets = centre + self.offsets
        ok = self._valid(centre, targets)
        idx = targets[ok] @ self._strides
        w = self.kernel[ok]
        return idx, w / w.sum()

    def sparse_batch(self, bins: ArrayLike) -> tuple[IntArray, FloatArray]:
        """``(B, K)`` indices and activations for states ``(B, n)``; padding has weight 0."""
        centre = _check_bins(bins, self.shape).reshape(-1, len(self.shape))
        targets = centre[:, None, :] + self.offsets[None, :, :]
        ok = self._valid(centre[:, None, :], targets)
        idx = np.where(ok, np.clip(targets, 0, self._shape_arr - 1) @ self._strides, 0)
        w = np.where(ok, self.kernel[None, :], 0.0)
        return idx, w / w.sum(axis=1, keepdims=True)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "shape": list(self.shape),
            "sigma": [float(s) for s in self.sigma],
            "radius": self.radius,
            "absent_bin": list(self.absent_bin),
        }


def dense(activation: Activation, bins: ArrayLike) -> FloatArray:
    """The full activation vector over all states (for tests and small grids).

    >>> dense(SingleActivation((2, 2)), [1, 0]).tolist()
    [0.0, 0.0, 1.0, 0.0]
    """
    idx, w = activation.sparse(bins)
    out = np.zeros(activation.n_states)
    out[idx] = w
    return out


def activation_from_dict(spec: dict[str, Any]) -> Activation:
    """Rebuild an activation from :meth:`to_dict` output.

    >>> activation_from_dict({"kind": "single", "shape": [3]}).n_states
    3
    """
    builders: dict[str, Any] = {
        "single": lambda s: SingleActivation(s["shape"]),
        "gaussian": lambda s: GaussianActivation(
            s["shape"], s.get("sigma", SIGMA), s.get("radius", RADIUS), s.get("absent_bin")
        ),
    }
    kind = spec.get("kind")
    if kind not in builders:
        msg = f"activation: kind: expected one of {sorted(builders)}, got {kind!r}"
        raise TrainingError(msg)
    try:
        act: Activation = builders[kind](spec)
    except (KeyError, TypeError, ValueError) as err:
        msg = f"activation: {kind}: malformed spec: {err}"
        raise TrainingError(msg) from err
    return act
