"""Benchmark the LeRobot v3.0 writer/reader against their floors.

Each figure is measured in a fresh subprocess (wall time and max RSS):

* ``encode``: PyAV-encode the camera frames alone (``VideoEncoder``), the floor
  of the video-mode writer;
* ``write_video``: ``DatasetWriter`` in video mode (state, action, camera);
* ``png``: PNG-encode the frames alone, the floor of image mode;
* ``write_image``: ``DatasetWriter`` with ``use_videos=False``;
* ``parquet``: ``pyarrow.parquet.write_table`` of the numeric columns alone;
* ``write_numeric``: ``DatasetWriter`` with numeric features only (includes
  per-episode stats and the exact global quantiles re-read at finalize);
* ``decode`` / ``read_video``: decoding the MP4 alone vs ``DatasetReader``.

Video-mode writing runs with 1x and 4x as many episodes (same episode
length) to show that memory is bounded by one episode (RSS flat).
Prints ratios writer / floor and ends with one JSON line.

``--checksums`` measures instead what the integrity checks cost: the writer
(video mode, as ingest writes; and numeric only) and the reader (every
episode of the numeric dataset) with the parquet page checksums and the
sidecar's SHA-256 records against the same run with both switched off in
the child process; the two alternate, best of ``--repeat``, and the ratios
with / without are printed.

    .venv/bin/python bench/datasets_format.py [--episodes 4] [--length 150] [--size 240x320]
    .venv/bin/python bench/datasets_format.py --checksums [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def frames(e: int, n: int, h: int, w: int) -> np.ndarray:
    """Moving gradient images (compressible, distinct)."""
    y, x = np.mgrid[0:h, 0:w]
    out = np.empty((n, h, w, 3), dtype=np.uint8)
    for k in range(n):
        out[k, ..., 0] = (x + 3 * k + 17 * e) % 256
        out[k, ..., 1] = (y + 2 * k) % 256
        out[k, ..., 2] = ((x + y) // 4 + k) % 256
    return out


def no_checksums() -> None:
    """Switch the integrity checks off in this (child) process: the baseline."""
    from dockrl.datasets.lerobot import tables
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.datasets.lerobot.writer import DatasetWriter

    tables.WRITE_OPTIONS["write_page_checksum"] = False
    tables.READ_OPTIONS["page_checksum_verification"] = False
    DatasetWriter._record_files = lambda self: None  # type: ignore[method-assign]
    DatasetReader.check_data_file = lambda self, path: None  # type: ignore[method-assign]


def child(mode: str, episodes: int, length: int, h: int, w: int, tmp: str) -> dict[str, Any]:
    from dockrl.datasets.lerobot.info import Feature
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.datasets.lerobot.tables import encode_png
    from dockrl.datasets.lerobot.video import VideoConfig, VideoEncoder, decode_frames
    from dockrl.datasets.lerobot.writer import DatasetWriter

    root = Path(tmp) / mode
    cam = Feature("video", (h, w, 3))
    feats = {"observation.state": Feature("float32", (3,)), "action": Feature("int64", (1,))}
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    n_frames = episodes * length
    if mode == "encode":
        enc = VideoEncoder(root / "v.mp4", width=w, height=h, fps=30, config=VideoConfig())
        for e in range(episodes):
            for img in frames(e, length, h, w):
                enc.add(img)
        enc.close()
    elif mode == "png":
        for e in range(episodes):
            for img in frames(e, length, h, w):
                encode_png(img)
    elif mode in ("write_video", "write_image"):
        with DatasetWriter(
            root, fps=30, features={**feats, "cam": cam}, use_videos=mode == "write_video"
        ) as wr:
            for e in range(episodes):
                for k, img in enumerate(frames(e, length, h, w)):
                    wr.add_frame(
                        {"observation.state": rng.normal(size=3), "action": [k % 6], "cam": img},
                        "bench",
                    )
                wr.save_episode()
    elif mode == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        n_frames = episodes * length * 100
        state = rng.normal(size=(n_frames, 3)).astype(np.float32)
        root.mkdir(parents=True)
        table = pa.table(
            {
                "observation.state": pa.FixedSizeListArray.from_arrays(pa.array(state.ravel()), 3),
                "action": pa.array(np.arange(n_frames) % 6),
            }
        )
        pq.write_table(table, root / "x.parquet")
    elif mode == "read_numeric":
        reader = DatasetReader(Path(tmp) / "write_numeric")
        n_frames = 0
        for i in range(reader.num_episodes):
            n_frames += len(reader.episode(i).frames["action"])
    elif mode == "write_numeric":
        n_frames = episodes * length * 100
        with DatasetWriter(root, fps=30, features=feats) as wr:
            per = n_frames // episodes
            for _ in range(episodes):
                for k in range(per):
                    wr.add_frame({"observation.state": rng.normal(size=3), "action": [k % 6]}, "b")
                wr.save_episode()
    elif mode in ("decode", "read_video"):
        src = Path(tmp) / "write_video"
        reader = DatasetReader(src)
        t0 = time.perf_counter()
        if mode == "read_video":
            for ep in reader.iter_episodes():
                assert ep.frames["cam"].shape[0] == length
        else:
            path = src / reader.info.video_file("cam", 0, 0)
            decode_frames(path, from_timestamp=0.0, num_frames=n_frames, fps=30)
    else:  # pragma: no cover
        raise SystemExit(f"unknown mode {mode}")
    seconds = time.perf_counter() - t0
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"seconds": seconds, "frames": n_frames, "rss_mb": rss_mb}


def run(
    mode: str, episodes: int, length: int, h: int, w: int, tmp: str, *, checks: bool = True
) -> dict[str, Any]:
    cmd = [sys.executable, __file__, "--child", mode, "--episodes", str(episodes)]
    cmd += ["--length", str(length), "--size", f"{h}x{w}", "--tmp", tmp]
    cmd += [] if checks else ["--no-checksums"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--length", type=int, default=150)
    parser.add_argument("--size", default="240x320")
    parser.add_argument("--checksums", action="store_true", help="the integrity checks' cost")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--child")
    parser.add_argument("--no-checksums", action="store_true")
    parser.add_argument("--tmp")
    args = parser.parse_args()
    h, w = (int(v) for v in args.size.split("x"))
    if args.child:
        if args.no_checksums:
            no_checksums()
        print(json.dumps(child(args.child, args.episodes, args.length, h, w, args.tmp)))
        return
    if args.checksums:
        checksum_costs(args.episodes, args.length, h, w, args.repeat)
        return
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("encode", "write_video", "decode", "read_video", "png", "write_image"):
            results[mode] = run(mode, args.episodes, args.length, h, w, tmp)
        for mode in ("parquet", "write_numeric"):
            results[mode] = run(mode, args.episodes, args.length, h, w, tmp)
        with tempfile.TemporaryDirectory() as tmp4:
            results["write_video_4x"] = run(
                "write_video", 4 * args.episodes, args.length, h, w, tmp4
            )
    ratios = {
        "write_video/encode": results["write_video"]["seconds"] / results["encode"]["seconds"],
        "read_video/decode": results["read_video"]["seconds"] / results["decode"]["seconds"],
        "write_image/png": results["write_image"]["seconds"] / results["png"]["seconds"],
        "write_numeric/parquet": results["write_numeric"]["seconds"]
        / results["parquet"]["seconds"],
        "rss_4x/rss_1x": results["write_video_4x"]["rss_mb"] / results["write_video"]["rss_mb"],
    }
    for name, r in results.items():
        fps = r["frames"] / r["seconds"]
        line = f"{name:16s} {r['frames']:7d} frames {r['seconds']:7.2f} s {fps:9.0f} f/s"
        print(f"{line} {r['rss_mb']:6.0f} MB")
    for name, value in ratios.items():
        print(f"{name:24s} {value:6.2f}")
    print(
        json.dumps(
            {
                "size": args.size,
                "episodes": args.episodes,
                "length": args.length,
                "results": results,
                "ratios": ratios,
            }
        )
    )


def checksum_costs(episodes: int, length: int, h: int, w: int, repeat: int) -> None:
    """Each mode with and without the integrity checks, alternated, best of ``repeat``."""
    best: dict[tuple[str, bool], dict[str, Any]] = {}
    for _ in range(repeat):
        for checks in (True, False):
            with tempfile.TemporaryDirectory() as tmp:
                for mode in ("write_video", "write_numeric", "read_numeric"):
                    r = run(mode, episodes, length, h, w, tmp, checks=checks)
                    key = (mode, checks)
                    if key not in best or r["seconds"] < best[key]["seconds"]:
                        best[key] = r
    ratios = {}
    for mode in ("write_video", "write_numeric", "read_numeric"):
        on, off = best[(mode, True)], best[(mode, False)]
        ratios[mode] = on["seconds"] / off["seconds"]
        print(
            f"{mode:14s} {on['frames']:7d} frames  with checks {on['seconds']:6.2f} s"
            f"  without {off['seconds']:6.2f} s  ratio {ratios[mode]:5.2f}"
        )
    print(
        json.dumps(
            {
                "size": f"{h}x{w}",
                "episodes": episodes,
                "length": length,
                "repeat": repeat,
                "ratios": ratios,
            }
        )
    )


if __name__ == "__main__":
    main()
