"""Benchmark `dockrl ingest` against its two floors: MCAP decoding and video encoding.

Generates a ROS 2 MCAP with a 640x480 rgb8 camera at 30 fps, a 100 Hz state
topic and a 10 Hz action topic (``--seconds`` long, default 20 s = 600
frames), and a 4x longer one. Each figure is measured in a fresh subprocess
(wall time, ``resource.getrusage`` max RSS of the process and its children):

* ``decode``: iterate every decoded message (mcap reader + ROS 2 decoder);
* ``encode``: PyAV-encode the same frames with the same codec settings;
* ``ingest``: ``dockrl.pipeline.stages.ingest.ingest`` (frames clocked by the camera).

Also printed: CPU seconds (user + sys, process and children) of each, so the
overlap can be judged on a busy machine: with two idle cores ingest's wall
time can approach max(decode, encode) only if its CPU time is close to
decode + encode. With ``--workers >= 2`` the reader processes are children
of the forkserver, so their CPU and RSS are not in these figures (main only).

Prints ratio = ingest / max(decode, encode) (target <= 1.25), the lower bound
CPU-time / cores puts on ingest's wall time (and the CPU budget the target
leaves on this machine), ingest frames/s
and the peak RSS for the 1x and 4x recordings (target: flat). The last line
is one JSON object with all figures.

    .venv/bin/python bench/ingest.py [--seconds 20] [--codec libsvtav1] [--workers 1]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

H, W, FPS, STATE_HZ, ACTION_HZ = 480, 640, 30, 100, 10
T0 = 1_767_225_600 * 1_000_000_000
NS = 1_000_000_000
CAMERA = "/camera/head/image_raw"

TOPIC_MAP = f"""
fps = {FPS}
task = "bench"
[clock]
topic = "{CAMERA}"
[state]
topic = "/perception/state"
fields = ["d", "phi", "alpha"]
max_age = 0.05
[action]
topic = "/teleop/action"
field = "data"
names = ["F", "B", "L", "R", "TL", "TR"]
max_age = 0.2
[cameras.head]
topic = "{CAMERA}"
max_age = 0.1
"""


def frame(k: int) -> np.ndarray:
    """A moving synthetic scene: gradients and a bright square travelling right."""
    y = np.arange(H, dtype=np.uint16)[:, None]
    x = np.arange(W, dtype=np.uint16)[None, :]
    img = np.empty((H, W, 3), dtype=np.uint8)
    img[..., 0] = ((x + 4 * k) % 256).astype(np.uint8)
    img[..., 1] = ((y + 2 * k) % 256).astype(np.uint8)
    img[..., 2] = ((x // 8 + y // 8 + k) % 256).astype(np.uint8)
    c = (8 * k) % (W - 64)
    img[200:264, c : c + 64] = 255
    return img


def make_recording(path: Path, seconds: float) -> int:
    """Write the benchmark MCAP; returns the number of camera frames."""
    from mcap_ros2.writer import Writer

    header = "std_msgs/Header header\n"
    deps = (
        "=" * 80
        + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
        + "=" * 80
        + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    )
    image_def = (
        header + "uint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n"
        "uint32 step\nuint8[] data\n" + deps
    )
    state_def = header + "float64 d\nfloat64 phi\nfloat64 alpha\n" + deps
    n_frames = int(seconds * FPS)
    pool = [frame(k).tobytes() for k in range(60)]
    events: list[tuple[int, int, int]] = []  # (time, kind, k): 0 image, 1 state, 2 action
    events += [(T0 + k * NS // FPS, 0, k) for k in range(n_frames)]
    events += [(T0 + k * NS // STATE_HZ, 1, k) for k in range(int(seconds * STATE_HZ))]
    events += [(T0 + k * NS // ACTION_HZ, 2, k) for k in range(int(seconds * ACTION_HZ))]
    events.sort()
    with path.open("wb") as f:
        w = Writer(f)
        s_img = w.register_msgdef("sensor_msgs/msg/Image", image_def)
        s_state = w.register_msgdef("dockrl_msgs/msg/State", state_def)
        s_act = w.register_msgdef("std_msgs/msg/String", "string data\n")
        for t, kind, k in events:
            hdr = {"stamp": {"sec": t // NS, "nanosec": t % NS}, "frame_id": "cam"}
            if kind == 0:
                msg = {"header": hdr, "height": H, "width": W, "encoding": "rgb8",
                       "is_bigendian": 0, "step": 3 * W, "data": pool[k % len(pool)]}  # fmt: skip
                w.write_message(CAMERA, s_img, msg, log_time=t)
            elif kind == 1:
                msg = {"header": hdr, "d": 100.0 - k * 0.01, "phi": 0.1, "alpha": -0.1}
                w.write_message("/perception/state", s_state, msg, log_time=t)
            else:
                w.write_message("/teleop/action", s_act, {"data": "FBLR"[k % 4]}, log_time=t)
        w.finish()
    return n_frames


# --- measurements (each runs in its own process) ---------------------------------
def _decode(mcap: Path) -> dict[str, Any]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    n = 0
    with mcap.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, _channel, _message, decoded in reader.iter_decoded_messages(
            log_time_order=False
        ):
            n += decoded is not None
    return {"messages": n}


def _encode(mcap: Path, codec: str, n_frames: int, out: Path) -> dict[str, Any]:
    import av

    from dockrl.datasets.video import VideoConfig
    from dockrl.pipeline.stages.ingest import CODEC_PRESETS

    cfg = VideoConfig(codec=codec, preset=CODEC_PRESETS[codec])
    pool = [frame(k) for k in range(60)]
    t = time.perf_counter()
    with av.open(str(out), "w") as container:
        stream: Any = container.add_stream(codec, rate=FPS, options=cfg.options())
        stream.width, stream.height, stream.pix_fmt = W, H, cfg.pix_fmt
        for k in range(n_frames):
            vf = av.VideoFrame.from_ndarray(pool[k % len(pool)], format="rgb24")
            container.mux(stream.encode(vf))
        container.mux(stream.encode())
    return {"frames": n_frames, "inner_s": time.perf_counter() - t}


def _ingest(mcap: Path, codec: str, workers: int, out: Path) -> dict[str, Any]:
    from dockrl.pipeline.stages.ingest import ingest

    tm = out.parent / "bench-map.toml"
    tm.write_text(TOPIC_MAP)
    res = ingest([mcap], tm, out, workers=workers, video_codec=codec, overwrite=True)
    return {"frames": res.report["summary"]["frames"], "dropped": res.report["summary"]["dropped"]}


def child(argv: list[str]) -> None:
    what, mcap = argv[0], Path(argv[1])
    t = time.perf_counter()
    if what == "decode":
        info = _decode(mcap)
    elif what == "encode":
        info = _encode(mcap, argv[2], int(argv[3]), Path(argv[4]))
    else:
        info = _ingest(mcap, argv[2], int(argv[3]), Path(argv[4]))
    info["seconds"] = time.perf_counter() - t
    me, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    info["cpu_s"] = me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime
    info["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    info["children_rss_mb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(json.dumps(info))


def run_child(*args: str) -> dict[str, Any]:
    out = subprocess.run(
        [sys.executable, __file__, "_child", *args], check=True, capture_output=True, text=True
    )
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--codec", default="libsvtav1", choices=["libsvtav1", "libx264"])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--long-factor", type=int, default=4)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="dockrl-bench-") as tmp:
        d = Path(tmp)
        short, long_ = d / "short.mcap", d / "long.mcap"
        n1 = make_recording(short, args.seconds)
        n4 = make_recording(long_, args.seconds * args.long_factor)
        print(f"recording: {n1} frames {W}x{H} @ {FPS} fps, state {STATE_HZ} Hz "
              f"({short.stat().st_size / 1e6:.0f} MB); long: {n4} frames")  # fmt: skip
        dec = run_child("decode", str(short))
        enc = run_child("encode", str(short), args.codec, str(n1), str(d / "raw.mp4"))
        ing = run_child("ingest", str(short), args.codec, str(args.workers), str(d / "ds1"))
        ing4 = run_child("ingest", str(long_), args.codec, str(args.workers), str(d / "ds4"))
    floor = max(dec["seconds"], enc["seconds"])
    ratio = ing["seconds"] / floor
    fps = ing["frames"] / ing["seconds"]
    peak1 = max(ing["rss_mb"], ing["children_rss_mb"])
    peak4 = max(ing4["rss_mb"], ing4["children_rss_mb"])
    print(f"raw decode  {dec['seconds']:7.2f} s  ({dec['messages']} messages)")
    print(f"raw encode  {enc['seconds']:7.2f} s  ({args.codec}, {n1} frames)")
    print(f"ingest      {ing['seconds']:7.2f} s  ({ing['frames']} frames, workers={args.workers})")
    print(f"ratio ingest / max(decode, encode) = {ratio:.2f}  (target <= 1.25)")
    cpu_ratio = ing["cpu_s"] / (dec["cpu_s"] + enc["cpu_s"])
    print(f"CPU seconds: decode {dec['cpu_s']:.2f}, encode {enc['cpu_s']:.2f}, "
          f"ingest {ing['cpu_s']:.2f} (ingest / (decode + encode) = {cpu_ratio:.2f})")  # fmt: skip
    # On a CPU-bound machine wall >= CPU / cores: the target needs ingest's CPU time
    # to fit in 1.25 * floor * cores, which decode + encode alone nearly fill.
    cores = len(os.sched_getaffinity(0))
    cpu_floor_s = ing["cpu_s"] / cores
    budget = 1.25 * floor * cores
    print(f"{cores} cores: ingest wall >= CPU / cores = {cpu_floor_s:.2f} s "
          f"(ratio >= {cpu_floor_s / floor:.2f}; cores busy {ing['cpu_s'] / ing['seconds']:.2f}); "
          f"ratio 1.25 needs ingest CPU <= {budget:.2f} s, decode + encode alone "
          f"{dec['cpu_s'] + enc['cpu_s']:.2f} s")  # fmt: skip
    print(f"ingest {fps:.1f} frames/s")
    print(f"peak RSS 1x {peak1:.0f} MB, {args.long_factor}x {peak4:.0f} MB "
          f"(ratio {peak4 / peak1:.2f}; main {ing['rss_mb']:.0f}/{ing4['rss_mb']:.0f} MB, "
          f"workers {ing['children_rss_mb']:.0f}/{ing4['children_rss_mb']:.0f} MB)")  # fmt: skip
    print(json.dumps({
        "frames": n1, "codec": args.codec, "workers": args.workers,
        "decode_s": round(dec["seconds"], 3), "encode_s": round(enc["seconds"], 3),
        "ingest_s": round(ing["seconds"], 3), "ratio": round(ratio, 3),
        "ingest_fps": round(fps, 1), "cpu_decode_s": round(dec["cpu_s"], 2),
        "cpu_encode_s": round(enc["cpu_s"], 2), "cpu_ingest_s": round(ing["cpu_s"], 2),
        "cpu_ratio": round(cpu_ratio, 3), "cores": cores,
        "ratio_cpu_bound": round(cpu_floor_s / floor, 3),
        "cpu_budget_for_target_s": round(budget, 2), "ingest_long_s": round(ing4["seconds"], 3),
        "peak_rss_mb_1x": round(peak1, 1), "peak_rss_mb_4x": round(peak4, 1),
        "rss_ratio_4x_1x": round(peak4 / peak1, 3),
    }))  # fmt: skip


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "_child":
        child(sys.argv[2:])
    else:
        main()
