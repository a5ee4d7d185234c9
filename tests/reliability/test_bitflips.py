"""Corruption is detected (issue 19, item 4): every byte of a data file, flipped.

A small dataset's data parquet file has each of its bytes flipped in turn
(one bit, ``^ 0x10``), and the dataset is read back through the reader, as
every stage reads it. No flip may be read as different data: each is either
rejected with a :class:`~dockrl.errors.DockrlError` (one line at the CLI) or
reads back values identical to the original. With the hashes the writer
records, every flip is rejected (and ``dockrl verify`` names the file);
without them (a lerobot-written dataset), the page checksums catch the flips
inside pages and the reader's checks the rest that would change a value.

Every byte is compared with its record (the reader's own check, cheap); the
whole read is run on every :data:`STRIDE`-th byte (a reader costs tens of
ms to open; ``DOCKRL_BITFLIP_STRIDE=1`` runs it on every byte).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot.checksums import FileRecord, check_file
from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.verify import verify_dataset
from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.errors import DatasetIntegrityError, DockrlError

DATA = "data/chunk-000/file-000.parquet"
#: The full read runs on every STRIDE-th flipped byte (1: every byte).
STRIDE = int(os.environ.get("DOCKRL_BITFLIP_STRIDE", "23"))
FEATURES = {
    "observation.state": Feature("float32", (3,), ["d", "phi", "alpha"]),
    "action": Feature("int64", (1,)),
    "next.reward": Feature("float32", (1,)),
}


def _episodes() -> Iterator[tuple[dict[str, np.ndarray], str]]:
    rng = np.random.default_rng(19)
    for n in (4, 3):
        yield (
            {
                "observation.state": rng.normal(30.0, 10.0, (n, 3)).astype(np.float32),
                "action": rng.integers(0, 6, (n, 1)),
                "next.reward": np.eye(1, n, n - 1, dtype=np.float32).reshape(n, 1),
            },
            "dock",
        )


def _values(root: Path) -> list[dict[str, np.ndarray]]:
    reader = DatasetReader(root)
    return [reader.episode(i).frames for i in range(reader.num_episodes)]


def _same(a: list[dict[str, np.ndarray]], b: list[dict[str, np.ndarray]]) -> bool:
    return len(a) == len(b) and all(
        x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
        for x, y in zip(a, b, strict=True)
    )


def _flips(path: Path, stride: int = 1) -> Iterator[int]:
    """Flip every ``stride``-th byte of ``path`` in turn (restored after each yield)."""
    original = path.read_bytes()
    try:
        for i in range(0, len(original), stride):
            data = bytearray(original)
            data[i] ^= 0x10
            path.write_bytes(bytes(data))
            yield i
    finally:
        path.write_bytes(original)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(
        tmp_path_factory.mktemp("flips") / "ds", _episodes(), fps=10, features=FEATURES
    )


def test_with_recorded_hashes_every_flip_is_rejected(dataset: Path) -> None:
    good = _values(dataset)
    assert verify_dataset(dataset).hashed == 1
    reader = DatasetReader(dataset)
    record = reader.record_of(dataset / DATA)
    assert record is not None
    size = (dataset / DATA).stat().st_size
    assert sum(1 for _ in _flips(dataset / DATA) if _rejected(dataset / DATA, record)) == size
    for i in _flips(dataset / DATA, 8 * STRIDE):  # the reader and verify, on a sample
        with pytest.raises(DockrlError) as caught:  # the hash, or the footer read at open
            _values(dataset)
        assert DATA in str(caught.value) and "\n" not in str(caught.value), i
        with pytest.raises(DatasetIntegrityError, match=rf"{DATA}: sha256 "):
            verify_dataset(dataset)
    assert _same(_values(dataset), good)  # restored


def _rejected(path: Path, record: FileRecord) -> bool:
    try:
        check_file(path, record)
    except DatasetIntegrityError:
        return True
    return False


def test_without_hashes_no_flip_is_read_as_different_data(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "unrecorded"
    shutil.copytree(dataset, root)
    side = root / "meta/dockrl.json"
    content = json.loads(side.read_text())
    del content["files"]
    side.write_text(json.dumps(content))
    good = _values(root)
    outcomes = {"rejected": 0, "identical": 0}
    for i in _flips(root / DATA, STRIDE):
        try:
            values = _values(root)
        except DockrlError as err:
            assert "\n" not in str(err), i
            outcomes["rejected"] += 1
            continue
        assert _same(values, good), f"byte {i}: flipped, read as different data"
        outcomes["identical"] += 1
    assert outcomes["rejected"] > 0 and outcomes["identical"] > 0  # both kinds happen
