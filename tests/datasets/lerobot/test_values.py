"""Tests of dockrl.datasets.lerobot.values: the writer's value checks."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.values import check_column, check_image, check_value, encoded_images
from dockrl.errors import FeatureError


def test_values_and_columns() -> None:
    feat = Feature("int64", (1,))
    assert check_value(np.float64(2.0), feat, "w").dtype == np.int64
    assert check_column(np.array([1, 2, 3]), feat, 3, "w").shape == (3, 1)
    with pytest.raises(FeatureError, match=r"^w: expected shape \[2\], got \[3\]"):
        check_value([1, 2, 3], Feature("float32", (2,)), "w")
    with pytest.raises(FeatureError, match=r"^w: expected int64 values, got non-integer \[0\.5\]"):
        check_value(0.5, feat, "w")
    with pytest.raises(FeatureError, match=r"^w: expected int64 values, got non-integer values"):
        check_column(np.full(20, 0.5), feat, 20, "w")
    with pytest.raises(FeatureError, match=r"^w: expected float32 values, got dtype <U1"):
        check_column(np.array(["a"]), Feature("float32", (1,)), 1, "w")


def test_images() -> None:
    feat = Feature("video", (4, 6, 3))
    assert check_image(np.zeros((3, 4, 6), np.uint8), feat, "w").shape == (4, 6, 3)
    assert check_image(np.ones((4, 6, 3)), feat, "w").max() == 255
    with pytest.raises(FeatureError, match=r"^w: float images must be in \[0, 1\]"):
        check_image(np.full((4, 6, 3), 2.0), feat, "w")
    with pytest.raises(FeatureError, match=r"^w: expected uint8 .* got int32"):
        check_image(np.zeros((4, 6, 3), np.int32), feat, "w")
    data = np.empty(2, dtype=object)
    data[:] = [b"a", bytearray(b"b")]
    assert encoded_images(data, 2, "w") == [b"a", b"b"]
    with pytest.raises(FeatureError, match=r"^w: expected 3 encoded images"):
        encoded_images(data, 3, "w")
