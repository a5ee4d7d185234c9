"""Memory is bounded under hostile input (issue 19, item 5): bombs under a memory limit.

Each probe runs ``dockrl`` in a subprocess whose address space is capped
(``RLIMIT_AS``, :data:`LIMIT`); the bombs are built here, in a few MB. A
bomb must give one line naming what it claims and the option that raises
the cap, and exit 1 - never a MemoryError or a traceback. The control
probes show the limit bites: the same bombs through the official readers
(what dockrl did before) run out of memory under it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.writer import write_dataset
from tests.bombs import mcap_bomb, png_claiming, ros1_bomb
from tests.mcap_builders import topic_map_toml
from tests.ros_builders import turtle_messages, write_ros1

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="RLIMIT_AS probes need Linux")

#: The address-space cap of every probe (bytes).
LIMIT = 1536 * 2**20
GIB = 2**30
ROOT = Path(__file__).resolve().parents[2]


def _limited(code: str) -> subprocess.CompletedProcess[str]:
    prelude = f"import resource\nresource.setrlimit(resource.RLIMIT_AS, ({LIMIT}, {LIMIT}))\n"
    return subprocess.run(
        [sys.executable, "-c", prelude + textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=180,
        cwd=ROOT,
        # one BLAS thread: each extra one reserves address space of its own
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    )


def _dockrl(*args: str) -> subprocess.CompletedProcess[str]:
    return _limited(f"from dockrl.cli import main\nmain({list(args)!r})")


def _one_line(result: subprocess.CompletedProcess[str], *parts: str) -> str:
    assert result.returncode == 1, (result.returncode, result.stderr[-2000:])
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr[-2000:]
    for part in parts:
        assert part in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def bombs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("bombs")
    mcap_bomb(d / "zstd.mcap", GIB)
    mcap_bomb(d / "lz4.mcap", GIB, compression="lz4")
    mcap_bomb(d / "lying.mcap", GIB, declared=2**20)
    bag = write_ros1(d / "turtle.bag", turtle_messages(), compression="lz4")
    ros1_bomb(bag, d / "lz4.bag", GIB)
    ros1_bomb(bag, d / "lying.bag", GIB, declared=bag.stat().st_size)
    (d / "map.toml").write_text(topic_map_toml("json", camera=False))
    return d


CLAIM = ("declares 1024.0 MiB uncompressed, over the limit of 512 MiB", "[limits] max_chunk_mb")


@pytest.mark.parametrize("name", ["zstd.mcap", "lz4.mcap", "lz4.bag"])
def test_a_chunk_claiming_a_gigabyte_is_one_line(bombs: Path, name: str) -> None:
    _one_line(_dockrl("inspect", str(bombs / name)), str(bombs / name), *CLAIM)


def test_ingest_of_a_bomb_is_one_line_and_writes_nothing(bombs: Path) -> None:
    out = bombs / "out"
    args = ["--topic-map", str(bombs / "map.toml"), "--out", str(out)]
    _one_line(_dockrl("ingest", str(bombs / "zstd.mcap"), *args), *CLAIM)
    assert not out.exists()


@pytest.mark.parametrize("name", ["lying.mcap", "lying.bag"])
def test_a_chunk_inflating_past_its_claim_stops_there(bombs: Path, name: str) -> None:
    line = _one_line(_dockrl("inspect", str(bombs / name)), "inflates to more than the")
    assert "corrupt" in line


@pytest.mark.parametrize("name", ["zstd.mcap", "lz4.bag"])
def test_control_the_official_readers_run_out_of_memory(bombs: Path, name: str) -> None:
    if name.endswith(".mcap"):
        code = f"""
            from mcap.reader import NonSeekingReader
            with open({str(bombs / name)!r}, "rb") as fh:
                for _ in NonSeekingReader(fh).iter_messages(): pass
        """
    else:
        code = f"""
            from rosbags.rosbag1 import Reader
            with Reader({str(bombs / name)!r}) as r:
                for _ in r.messages(): pass
        """
    result = _limited(code)
    assert result.returncode != 0
    # MemoryError, or lz4's "Failed to resize buffer" when its allocation fails
    assert "MemoryError" in result.stderr or "Failed to resize buffer" in result.stderr


def test_a_png_claiming_400_megapixels_is_refused_before_decoding() -> None:
    png = png_claiming(20000, 20000)
    code = f"""
        from dockrl.datasets.recordings.messages import decode_image
        from dockrl.datasets.recordings.model import SourceMessage
        from dockrl.errors import LimitError
        png = {png!r}
        msg = SourceMessage("r.mcap", "/cam", 7, b"", lambda data: {{"format": "png", "data": png}})
        try:
            decode_image(msg)
        except LimitError as err:
            print(err)
    """
    result = _limited(code)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == (
        "r.mcap: topic /cam: log_time 7: png image: image of 20000x20000 pixels (400.0"
        " megapixels) is over the limit of 100 (not decoded; if the recording is genuine,"
        " raise [limits] max_image_megapixels in the topic map)"
    )


def test_info_json_claiming_a_huge_shape_is_one_line(tmp_path: Path) -> None:
    feats = {"observation.state": Feature("float32", (2,)), "action": Feature("int64", (1,))}
    eps = [({"observation.state": np.ones((5, 2)), "action": np.zeros((5, 1), np.int64)}, "t")]
    root = write_dataset(tmp_path / "ds", eps, fps=10, features=feats)
    info = root / "meta/info.json"
    data = json.loads(info.read_text())
    data["features"]["observation.state"]["shape"] = [1_000_000_000]
    info.write_text(json.dumps(data))
    result = _dockrl("view", str(root), "--out", str(tmp_path / "v"))
    _one_line(
        result,
        "features.observation.state.shape: declares [1000000000] but",
        "holds 2 value(s) per frame",
    )
    assert not (tmp_path / "v").exists()
