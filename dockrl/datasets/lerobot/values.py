"""Check and convert the values handed to the dataset writer (one frame or a column).

Numeric values must have the feature's shape (a scalar counts as shape
(1,)) and be convertible to its dtype without loss (floats given for an
integer feature must be whole numbers); images are (H, W, 3) or (3, H, W)
uint8, or float in [0, 1]. Every error is a
:class:`~dockrl.errors.FeatureError` naming ``where``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from dockrl.datasets.lerobot.info import Feature
from dockrl.errors import FeatureError

NDArray = npt.NDArray[Any]


def _convert(arr: NDArray, feat: Feature, where: str) -> NDArray:
    target = np.dtype(feat.dtype)
    if arr.dtype.kind in "fc" and target.kind in "iub":
        if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            shown = arr.tolist() if arr.size <= 16 else "values"
            msg = f"{where}: expected {feat.dtype} values, got non-integer {shown}"
            raise FeatureError(msg)
    elif arr.dtype.kind not in "biuf":
        msg = f"{where}: expected {feat.dtype} values, got dtype {arr.dtype}"
        raise FeatureError(msg)
    return arr.astype(target, copy=False)


def check_value(value: Any, feat: Feature, where: str) -> NDArray:
    """One frame's value of a numeric feature, shaped ``feat.shape``.

    >>> check_value(3, Feature("int64", (1,)), "x").tolist()
    [3]
    """
    arr = np.asarray(value)
    if arr.shape == ():
        arr = arr.reshape(1)
    if arr.shape != feat.shape:
        msg = f"{where}: expected shape {list(feat.shape)}, got {list(arr.shape)}"
        raise FeatureError(msg)
    return _convert(arr, feat, where)


def check_column(values: Any, feat: Feature, n: int, where: str) -> NDArray:
    """A numeric column of ``n`` frames as (n, *shape) in the feature's dtype.

    >>> check_column([1.0, 2.0], Feature("int64", (1,)), 2, "x").tolist()
    [[1], [2]]
    """
    arr = np.asarray(values)
    if arr.ndim == 1 and feat.shape == (1,):
        arr = arr.reshape(-1, 1)
    if arr.shape != (n, *feat.shape):
        msg = f"{where}: expected shape {[n, *feat.shape]}, got {list(arr.shape)}"
        raise FeatureError(msg)
    return _convert(arr, feat, where)


def check_image(value: Any, feat: Feature, where: str) -> NDArray:
    """One frame of an image/video feature as contiguous (H, W, 3) uint8."""
    arr = np.asarray(value)
    h, w, c = feat.shape
    if arr.shape == (c, h, w) and arr.shape != (h, w, c):
        arr = np.transpose(arr, (1, 2, 0))
    if arr.shape != (h, w, c):
        msg = f"{where}: expected an image of shape [{h}, {w}, {c}], got {list(arr.shape)}"
        raise FeatureError(msg)
    if arr.dtype.kind == "f":
        if arr.size and (np.nanmin(arr) < 0.0 or np.nanmax(arr) > 1.0):
            msg = f"{where}: float images must be in [0, 1]"
            raise FeatureError(msg)
        arr = np.round(arr * 255.0).astype(np.uint8)
    elif arr.dtype != np.uint8:
        msg = f"{where}: expected uint8 (or float in [0, 1]) pixels, got {arr.dtype}"
        raise FeatureError(msg)
    return np.ascontiguousarray(arr)


def encoded_images(value: NDArray, n: int, where: str) -> list[bytes]:
    """``n`` encoded images (an object array of bytes, e.g. PNG) as a list."""
    if value.shape != (n,) or not all(isinstance(b, bytes | bytearray) for b in value):
        msg = f"{where}: expected {n} encoded images (bytes), got shape {list(value.shape)}"
        raise FeatureError(msg)
    return [bytes(b) for b in value]


@dataclass(frozen=True)
class EpisodeTasks:
    """The task of every frame as indices into ``texts`` (no per-frame strings).

    >>> EpisodeTasks(["a", "b"], np.array([1, 1, 0])).frame_texts()
    ['b', 'b', 'a']
    """

    texts: Sequence[str]
    index: NDArray

    def __len__(self) -> int:
        return len(self.index)

    def frame_texts(self) -> list[str]:
        """The task text of each frame."""
        return [self.texts[int(i)] for i in self.index]
