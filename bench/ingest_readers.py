"""Ingest of real recordings against a bare reader loop over the same mapped topics.

    .venv/bin/python bench/ingest_readers.py [--repeats 5]

Two corpus recordings (``DOCKRL_REAL_RECORDINGS``, else ``../shared/real-recordings``):
``ros2-mcap-plotjuggler-tests/test_large_file.mcap`` (50 000 Float64 messages, one
frame per message; their CDR header says big-endian over little-endian payloads, so
both sides decode them little-endian: ``cdr_little_endian`` / the header rewritten)
and the turtle ``cmd_vel`` rosbag2 sqlite bag (113 Twist messages). Baseline: the
official reader decoding every mapped message and collecting the mapped fields (mcap +
mcap-ros2-support; rosbags for the bag).
Measured: the reading side alone (``file_events``: open, decode, as-of sync;
nothing written) and the whole ``ingest(..., workers=0)`` into a fresh
directory (adds the LeRobot writer). Runs alternate, best of ``--repeats``;
prints both ratios. Goal <= 1.5x.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dockrl.datasets.recordings.topic_map import load_topic_map  # noqa: E402
from dockrl.pipeline.stages.ingest import IngestOptions, ingest  # noqa: E402
from dockrl.pipeline.stages.ingest_read import file_events  # noqa: E402
from tests.conftest import real_recordings_dir  # noqa: E402

LARGE = "ros2-mcap-plotjuggler-tests/test_large_file.mcap"
TURTLE = "ros2-db3-turtle-cmd-vel/turtle_cmd_vel.mcap"
LARGE_MAP = """
fps = 1000
task = "plot"
cdr_little_endian = ["/bulk/data"]
[clock]
topic = "/bulk/data"
[state]
topic = "/bulk/data"
fields = ["data"]
[action]
topic = "/bulk/data"
field = "data"
vector = true
names = ["value"]
"""


def bare_mcap(path: Path) -> int:
    """mcap's reader + mcap-ros2's decoder over /bulk/data (each header rewritten to
    little-endian, as the file's payloads are), collecting `data`."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    values = []
    decoders: dict[int, Callable[[bytes], object]] = {}
    with path.open("rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(topics=["/bulk/data"]):
            decode = decoders.get(channel.id)
            if decode is None:
                found = DecoderFactory().decoder_for(channel.message_encoding, schema)
                assert found is not None
                decode = decoders[channel.id] = found
            data = message.data
            msg: Any = decode(b"\x00\x01" + data[2:] if data[1] == 0 else data)
            values.append(msg.data)
    return len(values)


def bare_rosbags(path: Path) -> int:
    """rosbags' reader + the humble typestore over /turtle1/cmd_vel, collecting 2 fields."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    values = []
    db3 = next(path.glob("*.db3"))  # the storage file (the dir's metadata QoS trap aside)
    with Reader(db3) as reader:
        conns = [c for c in reader.connections if c.topic == "/turtle1/cmd_vel"]
        for conn, _, data in reader.messages(connections=conns):
            msg = store.deserialize_cdr(data, conn.msgtype)
            values.append((msg.linear.x, msg.angular.z))
    return len(values)


def timed(fn: Callable[[], object]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def bench(name: str, path: Path, tmap: Path, bare: Callable[[Path], int], repeats: int) -> float:
    """Best-of times of the bare loop, ingest's reading side and the whole ingest."""
    work = Path(tempfile.mkdtemp())
    best = {"bare": float("inf"), "read": float("inf"), "ingest": float("inf")}
    parsed = load_topic_map(tmap)
    frames = 0
    try:
        for k in range(repeats):
            out = work / f"ds{k}"
            best["bare"] = min(best["bare"], timed(lambda: bare(path)))
            # the reading side alone: open, decode, sync (frames built, nothing written)
            best["read"] = min(
                best["read"], timed(lambda: sum(1 for _ in file_events(str(path), parsed)))
            )
            start = time.perf_counter()
            res = ingest(
                [path], tmap, out, IngestOptions(workers=0, report_path=work / f"r{k}.json")
            )
            best["ingest"] = min(best["ingest"], time.perf_counter() - start)
            frames = res.report["summary"]["frames"]
            shutil.rmtree(out)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    ratio = best["ingest"] / best["bare"]
    print(
        f"{name}: {frames} frames; bare reader loop {best['bare']:.3f} s; ingest reading side "
        f"{best['read']:.3f} s ({best['read'] / best['bare']:.2f}x); whole ingest "
        f"{best['ingest']:.3f} s ({ratio:.2f}x) (best of {repeats}, alternating)"
    )
    return ratio


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    corpus = real_recordings_dir()
    if corpus is None:
        sys.exit("no corpus: set DOCKRL_REAL_RECORDINGS")
    with tempfile.TemporaryDirectory() as tmp:
        large_map = Path(tmp) / "large.toml"
        large_map.write_text(LARGE_MAP)
        turtle_map = ROOT / "tests" / "corpus_maps" / "turtle-cmd-vel.toml"
        bench("test_large_file.mcap", corpus / LARGE, large_map, bare_mcap, args.repeats)
        bench("turtle cmd_vel (.db3)", corpus / TURTLE, turtle_map, bare_rosbags, args.repeats)


if __name__ == "__main__":
    main()
