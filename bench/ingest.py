"""Benchmark `dockrl ingest` against its floors and against lerobot 0.4.4's own writer.

Generates a ROS 2 MCAP with a 640x480 rgb8 camera at 30 fps, a 100 Hz state
topic and a 10 Hz action topic (``--seconds`` long, default 20 s = 600
frames), and a 4x longer one. Each figure is measured in a fresh subprocess
(wall time; CPU seconds; peak RSS = ``VmHWM``):

* ``ingest``: ``dockrl.pipeline.stages.ingest.ingest`` (frames clocked by the camera);
* ``lerobot`` (when ``DOCKRL_LEROBOT_PYTHON`` names a lerobot 0.4.4 python):
  ``LeRobotDataset.create(..., streaming_encoding=True)`` / ``add_frame`` /
  ``save_episode`` / ``finalize`` on the same frames from memory, same codec,
  crf, GOP and preset (bench/lerobot_writer.py). ``ingest`` and ``lerobot``
  are alternated, best of ``--repeat`` (3) each; ``ratio_vs_lerobot`` =
  dockrl frames/s / lerobot frames/s (goal >= 1.5). dockrl's figure includes
  reading and decoding the MCAP, lerobot's starts from decoded frames;
* where ingest's time goes, each part alone, sequential CPU work (ingest
  overlaps them on a reader thread and an encoder thread): ``read`` (MCAP
  chunks and records, CRCs checked) and ``read_nocrc`` (unchecked; the
  difference is the CRC cost), ``cdr`` (+ CDR decoding of the state and
  action messages), ``image`` (+ camera messages to RGB arrays), ``sync`` (+ the as-of join:
  dockrl's whole reading side), ``stats`` (exact pixel histograms of the
  frames from memory) and ``encode`` (PyAV encoding of the frames).

Prints the breakdown, ``ratio_vs_lerobot``, ingest / max(decode, encode)
(the old floor ratio), frames/s, peak RSS for the 1x and 4x recordings (flat)
and the machine's 1-minute load average; the last line is one JSON object
with every figure.

With ``--passthrough`` it measures instead a camera recorded as compressed
video (``foxglove.CompressedVideo`` H.264, keyframe every 30 frames, made once
with libx264): ingest keeping the recorded packets (passthrough, the default)
against ingest re-encoding the same frames (``passthrough = false``: decoded,
then encoded with ``--codec``), alternated, best of ``--repeat`` each; it
prints ``passthrough_speedup`` (goal >= 20) and one JSON line.

``ratio_vs_lerobot_end_to_end``: the peer a user would write without dockrl,
LeRobot's writer fed by the ``mcap`` reader decoding the same file (every
camera message a frame, the latest state and action joined;
bench/lerobot_writer.py ``--from-mcap``; needs ``mcap`` and
``mcap-ros2-support`` in the lerobot env), beside ``ratio_vs_lerobot`` (the
peer fed from memory).

    .venv/bin/python bench/ingest.py [--seconds 20] [--codec libsvtav1] [--workers 1] [--repeat 3]
    .venv/bin/python bench/ingest.py --passthrough [--seconds 20] [--repeat 3]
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


def camera_topic(i: int) -> str:
    """Camera ``i``'s topic: ``CAMERA`` for the first, ``/camera/cam<i>/image_raw`` after."""
    return CAMERA if i == 0 else f"/camera/cam{i}/image_raw"


def topic_map_text(cameras: int = 1) -> str:
    """The topic map of a ``make_recording(..., cameras=cameras)`` recording (clocked by
    the first camera, ``head``; the others ``cam1``, ``cam2``, ... join as of its frames)."""
    text = f"""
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
"""
    for i in range(cameras):
        name = "head" if i == 0 else f"cam{i}"
        text += f'[cameras.{name}]\ntopic = "{camera_topic(i)}"\nmax_age = 0.1\n'
    return text


TOPIC_MAP = topic_map_text(1)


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


def make_recording(
    path: Path, seconds: float, cameras: int = 1, video: list[bytes] | None = None
) -> int:
    """Write the benchmark MCAP; returns the number of camera frames (per camera).

    ``cameras > 1``: more cameras of the same scene at the same rate, each
    image 1 us before the first camera's (so it joins that frame as of its time).
    ``video``: the first camera's frames as these H.264 packets instead
    (``foxglove_msgs/msg/CompressedVideo``).
    """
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
    # (time, kind, k): kind 0 image, 1 state, 2 action, 2 + i camera i > 0
    events: list[tuple[int, int, int]] = []
    events += [(T0 + k * NS // FPS, 0, k) for k in range(n_frames)]
    for i in range(1, cameras):
        events += [(T0 + k * NS // FPS - 1000, 2 + i, k) for k in range(n_frames)]
    events += [(T0 + k * NS // STATE_HZ, 1, k) for k in range(int(seconds * STATE_HZ))]
    events += [(T0 + k * NS // ACTION_HZ, 2, k) for k in range(int(seconds * ACTION_HZ))]
    events.sort()
    with path.open("wb") as f:
        w = Writer(f)
        s_img = w.register_msgdef("sensor_msgs/msg/Image", image_def)
        video_def = (
            "builtin_interfaces/Time timestamp\nstring frame_id\nuint8[] data\nstring format\n"
            + deps[deps.index("=" * 80, 1) :]
        )
        s_video = w.register_msgdef("foxglove_msgs/msg/CompressedVideo", video_def)
        s_state = w.register_msgdef("dockrl_msgs/msg/State", state_def)
        s_act = w.register_msgdef("std_msgs/msg/String", "string data\n")
        for t, kind, k in events:
            hdr = {"stamp": {"sec": t // NS, "nanosec": t % NS}, "frame_id": "cam"}
            if kind == 0 and video is not None:
                msg = {"timestamp": hdr["stamp"], "frame_id": "cam", "data": video[k],
                       "format": "h264"}  # fmt: skip
                w.write_message(CAMERA, s_video, msg, log_time=t)
            elif kind == 0 or kind > 2:
                msg = {"header": hdr, "height": H, "width": W, "encoding": "rgb8",
                       "is_bigendian": 0, "step": 3 * W, "data": pool[k % len(pool)]}  # fmt: skip
                topic = camera_topic(0 if kind == 0 else kind - 2)
                w.write_message(topic, s_img, msg, log_time=t)
            elif kind == 1:
                msg = {"header": hdr, "d": 100.0 - k * 0.01, "phi": 0.1, "alpha": -0.1}
                w.write_message("/perception/state", s_state, msg, log_time=t)
            else:
                w.write_message("/teleop/action", s_act, {"data": "FBLR"[k % 4]}, log_time=t)
        w.finish()
    return n_frames


#: Keyframe interval of the compressed-video recording (--passthrough).
VIDEO_GOP = 30


def make_video_recording(path: Path, seconds: float) -> int:
    """The benchmark recording with the camera as ``foxglove_msgs/msg/CompressedVideo``
    H.264 (libx264 ultrafast, no B-frames, a keyframe every ``VIDEO_GOP``); the same state
    and action topics. Returns the number of camera frames."""
    from fractions import Fraction

    import av

    n_frames = int(seconds * FPS)
    enc = av.CodecContext.create("libx264", "w")
    enc.width, enc.height, enc.pix_fmt = W, H, "yuv420p"
    enc.time_base, enc.framerate = Fraction(1, FPS), FPS
    enc.options = {"preset": "ultrafast", "bf": "0", "g": str(VIDEO_GOP), "tune": "zerolatency"}
    packets: list[bytes] = []
    for k in range(n_frames):
        vf = av.VideoFrame.from_ndarray(frame(k), format="rgb24").reformat(format="yuv420p")
        vf.pts = k
        packets += [bytes(p) for p in enc.encode(vf)]
    packets += [bytes(p) for p in enc.encode(None)]
    make_recording(path, seconds, video=packets)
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


def _read(mcap: Path, crc: bool) -> dict[str, Any]:
    from mcap.reader import SeekingReader

    n = 0
    with mcap.open("rb") as f:
        reader = SeekingReader(f, validate_crcs=crc)
        for _item in reader.iter_messages(log_time_order=True):
            n += 1
    return {"messages": n}


def _topic_map_of(d: Path) -> Any:
    from dockrl.datasets.recordings.topic_map import load_topic_map

    tm = d / "bench-map.toml"
    tm.write_text(TOPIC_MAP)
    return load_topic_map(tm)


def _reading(mcap: Path, upto: str) -> dict[str, Any]:
    """dockrl's reading side up to ``upto``: cdr | image | sync."""
    from dockrl.datasets.recordings.mcap import McapSource
    from dockrl.datasets.recordings.messages import decode_image
    from dockrl.pipeline.stages.ingest_read import file_events

    tmap = _topic_map_of(mcap.parent)
    n = 0
    if upto == "sync":
        for kind, _payload in file_events(str(mcap), tmap):
            n += kind == "frame"
        return {"frames": n}
    with McapSource(mcap) as src:
        for msg in src.iter_messages(tmap.topics()):
            if msg.topic != CAMERA:
                msg.decode()  # CDR of the state and action messages
            elif upto == "image":
                decode_image(msg)  # camera messages straight to RGB arrays
            n += 1
    return {"messages": n}


def _stats(n_frames: int) -> dict[str, Any]:
    from dockrl.datasets.lerobot.stats import ImageHistogram

    pool = [frame(k) for k in range(60)]
    t = time.perf_counter()
    hist = ImageHistogram()
    for k in range(n_frames):
        hist.add(pool[k % len(pool)])
    hist.stats()
    return {"frames": n_frames, "inner_s": time.perf_counter() - t}


def _encode(mcap: Path, codec: str, n_frames: int, out: Path) -> dict[str, Any]:
    import av

    from dockrl.datasets.lerobot.video import VideoConfig
    from dockrl.pipeline.stages.ingest_write import CODEC_PRESETS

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


def _ingest(
    mcap: Path, codec: str, workers: int, out: Path, passthrough: str = ""
) -> dict[str, Any]:
    """One ingest; ``passthrough`` "true" / "false" sets the camera's topic-map key."""
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest

    tm = out.parent / f"bench-map{passthrough}.toml"
    text = TOPIC_MAP + (f"passthrough = {passthrough}\n" if passthrough else "")
    if passthrough == "none":  # the same ingest without the camera: what the video adds
        text = TOPIC_MAP[: TOPIC_MAP.index("[cameras.head]")]
    tm.write_text(text)
    res = ingest([mcap], tm, out, IngestOptions(workers=workers, video_codec=codec, overwrite=True))
    files = res.report["files"][0]
    return {
        "frames": res.report["summary"]["frames"],
        "dropped": res.report["summary"]["dropped"],
        "video": files.get("video", {}).get(CAMERA),
    }


def _preload() -> None:
    """Import every module a measurement uses, so no timing includes imports (the
    lerobot peer's timing excludes its imports too)."""
    import av  # noqa: F401
    import cv2  # noqa: F401
    import mcap.reader  # noqa: F401
    import mcap_ros2.decoder  # noqa: F401

    import dockrl.datasets.lerobot.stats
    import dockrl.datasets.lerobot.writer
    import dockrl.datasets.recordings.mcap
    import dockrl.pipeline.stages.ingest  # noqa: F401


def child(argv: list[str]) -> None:
    what, mcap = argv[0], Path(argv[1])
    _preload()
    t = time.perf_counter()
    if what == "decode":
        info = _decode(mcap)
    elif what in ("read", "read_nocrc"):
        info = _read(mcap, crc=what == "read")
    elif what in ("cdr", "image", "sync"):
        info = _reading(mcap, what)
    elif what == "stats":
        info = _stats(int(argv[2]))
    elif what == "encode":
        info = _encode(mcap, argv[2], int(argv[3]), Path(argv[4]))
    else:
        info = _ingest(mcap, argv[2], int(argv[3]), Path(argv[4]), *argv[5:])
    info["seconds"] = time.perf_counter() - t
    me, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    info["cpu_s"] = me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime
    info["rss_mb"] = _vm_hwm_kb() / 1024  # not ru_maxrss: it carries the parent's RSS
    info["children_rss_mb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(json.dumps(info))


def _vm_hwm_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return 0


def run_lerobot(python: str, root: Path, n_frames: int, mcap: Path | None = None) -> dict[str, Any]:
    """One run of lerobot's writer (bench/lerobot_writer.py) in a fresh process; with
    ``mcap`` fed by the mcap reader decoding that recording (end to end)."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HOME": str(root.parent / "hf-home")}
    script = Path(__file__).resolve().parent / "lerobot_writer.py"
    source = ["--from-mcap", str(mcap)] if mcap is not None else []
    out = subprocess.run(
        [python, str(script), str(root), str(n_frames), *source],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    )
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def run_child(*args: str) -> dict[str, Any]:
    out = subprocess.run(
        [sys.executable, __file__, "_child", *args], check=True, capture_output=True, text=True
    )
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main_passthrough(args: argparse.Namespace) -> None:
    """--passthrough: recorded H.264 kept as it is vs decoded and re-encoded."""
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="dockrl-bench-") as tmp:
        d = Path(tmp)
        rec = d / "video.mcap"
        n = make_video_recording(rec, args.seconds)
        print(f"recording: {n} frames {W}x{H} @ {FPS} fps as H.264 packets "
              f"(keyframe every {VIDEO_GOP}; {rec.stat().st_size / 1e6:.1f} MB)")  # fmt: skip
        best: dict[str, dict[str, Any]] = {}
        for _ in range(args.repeat):  # alternated, best of --repeat each
            for mode in ("true", "false", "none"):
                run = run_child("ingest", str(rec), args.codec, "1", str(d / f"ds-{mode}"), mode)
                if mode not in best or run["seconds"] < best[mode]["seconds"]:
                    best[mode] = run
    kept, redone, bare = best["true"], best["false"], best["none"]
    speedup = redone["seconds"] / kept["seconds"]
    # the camera's own cost: the run minus the same ingest without the camera
    cam_kept = max(kept["seconds"] - bare["seconds"], 1e-3)
    cam_speedup = (redone["seconds"] - bare["seconds"]) / cam_kept
    for mode, run in (("passthrough", kept), (f"re-encode ({args.codec})", redone)):
        rate = run["frames"] / run["seconds"]
        print(f"{mode:24s} {run['seconds']:7.2f} s  {rate:8.1f} frames/s  CPU {run['cpu_s']:.2f}"
              f" s  peak RSS {run['rss_mb']:.0f} MB  {run['video']}")  # fmt: skip
    print(f"{'without the camera':24s} {bare['seconds']:7.2f} s  (state and action only: the"
          " reading and writing both runs pay)")  # fmt: skip
    print(f"passthrough_speedup = {speedup:.1f}  (whole ingest; goal >= 20; best of {args.repeat},"
          f" load average {load_start:.1f} -> {os.getloadavg()[0]:.1f})")  # fmt: skip
    cam_redone = redone["seconds"] - bare["seconds"]
    print(f"camera_speedup = {cam_speedup:.1f}  (the camera's own cost: each run minus the one"
          f" without the camera, {cam_redone:.2f} s vs {cam_kept:.2f} s)")  # fmt: skip
    print(json.dumps({
        "frames": n, "codec": args.codec, "repeat": args.repeat, "gop": VIDEO_GOP,
        "passthrough_s": round(kept["seconds"], 3), "reencode_s": round(redone["seconds"], 3),
        "passthrough_cpu_s": round(kept["cpu_s"], 2), "reencode_cpu_s": round(redone["cpu_s"], 2),
        "passthrough_speedup": round(speedup, 2), "no_camera_s": round(bare["seconds"], 3),
        "camera_speedup": round(cam_speedup, 2),
        "load_avg_1m": [round(load_start, 2), round(os.getloadavg()[0], 2)],
    }))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--codec", default="libsvtav1", choices=["libsvtav1", "libx264"])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--long-factor", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--passthrough", action="store_true", help="recorded H.264: kept vs re-encoded")
    args = ap.parse_args()
    if args.passthrough:
        main_passthrough(args)
        return
    lerobot_py = os.environ.get("DOCKRL_LEROBOT_PYTHON")
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="dockrl-bench-") as tmp:
        d = Path(tmp)
        short, long_ = d / "short.mcap", d / "long.mcap"
        n1 = make_recording(short, args.seconds)
        n4 = make_recording(long_, args.seconds * args.long_factor)
        print(f"recording: {n1} frames {W}x{H} @ {FPS} fps, state {STATE_HZ} Hz "
              f"({short.stat().st_size / 1e6:.0f} MB); long: {n4} frames")  # fmt: skip
        parts = {
            "read": run_child("read", str(short)),
            "read_nocrc": run_child("read_nocrc", str(short)),
            "cdr": run_child("cdr", str(short)),
            "image": run_child("image", str(short)),
            "sync": run_child("sync", str(short)),
            "stats": run_child("stats", str(short), str(n1)),
        }
        dec = run_child("decode", str(short))
        enc = run_child("encode", str(short), args.codec, str(n1), str(d / "raw.mp4"))
        ing: dict[str, Any] = {"seconds": float("inf")}
        peer: dict[str, Any] = {"seconds": float("inf")}
        e2e: dict[str, Any] = {"seconds": float("inf")}
        for rep in range(args.repeat):  # alternated, best of --repeat each
            run = run_child("ingest", str(short), args.codec, str(args.workers), str(d / "ds1"))
            ing = run if run["seconds"] < ing["seconds"] else ing
            if lerobot_py and args.codec == "libsvtav1":
                got = run_lerobot(lerobot_py, d / f"lerobot-{rep}", n1)
                peer = got if got["seconds"] < peer["seconds"] else peer
                got = run_lerobot(lerobot_py, d / f"lerobot-mcap-{rep}", n1, short)
                e2e = got if got["seconds"] < e2e["seconds"] else e2e
        ing4 = run_child("ingest", str(long_), args.codec, str(args.workers), str(d / "ds4"))
    floor = max(dec["seconds"], enc["seconds"])
    ratio = ing["seconds"] / floor
    fps = ing["frames"] / ing["seconds"]
    peak1 = max(ing["rss_mb"], ing["children_rss_mb"])
    peak4 = max(ing4["rss_mb"], ing4["children_rss_mb"])
    sec = {k: v["seconds"] for k, v in parts.items()}
    breakdown = {
        "mcap_read": sec["read_nocrc"],
        "crc": sec["read"] - sec["read_nocrc"],
        "cdr_decode": sec["cdr"] - sec["read"],
        "image_to_array": sec["image"] - sec["cdr"],
        "sync_and_frames": sec["sync"] - sec["image"],
        "statistics": parts["stats"]["inner_s"],
        "encode": enc["inner_s"],
    }
    print("where the time goes (each part alone, sequential):")
    for name, value in breakdown.items():
        print(f"  {name:16s} {value:7.2f} s")
    print(f"  {'reading side':16s} {sec['sync']:7.2f} s (read + decode + sync)")
    print(f"ingest      {ing['seconds']:7.2f} s  ({ing['frames']} frames, workers={args.workers},"
          f" best of {args.repeat}; CPU {ing['cpu_s']:.2f} s)")  # fmt: skip
    out: dict[str, Any] = {}
    if np.isfinite(peer["seconds"]):
        peer_fps = peer["frames"] / peer["seconds"]
        out["lerobot_s"] = round(peer["seconds"], 3)
        out["lerobot_fps"] = round(peer_fps, 1)
        out["ratio_vs_lerobot"] = round(fps / peer_fps, 3)
        print(f"lerobot     {peer['seconds']:7.2f} s  (LeRobotDataset streaming_encoding=True,"
              f" frames from memory, best of {args.repeat})")  # fmt: skip
        print(f"ratio_vs_lerobot = {fps / peer_fps:.2f}  (dockrl {fps:.1f} frames/s incl. MCAP"
              f" decoding / lerobot {peer_fps:.1f} frames/s; goal >= 1.5)")  # fmt: skip
        out["cpu_lerobot_s"] = round(peer["cpu_s"], 2)
        e2e_fps = e2e["frames"] / e2e["seconds"]
        out["lerobot_end_to_end_s"] = round(e2e["seconds"], 3)
        out["ratio_vs_lerobot_end_to_end"] = round(fps / e2e_fps, 3)
        print(f"lerobot e2e {e2e['seconds']:7.2f} s  (the same writer fed by the mcap reader"
              f" decoding the recording, best of {args.repeat})")  # fmt: skip
        print(f"ratio_vs_lerobot_end_to_end = {fps / e2e_fps:.2f}  (dockrl {fps:.1f} / lerobot"
              f" end to end {e2e_fps:.1f} frames/s)")  # fmt: skip
        print(f"CPU seconds: dockrl {ing['cpu_s']:.2f}, lerobot {peer['cpu_s']:.2f}, raw encode"
              f" {enc['cpu_s']:.2f}")  # fmt: skip
    else:
        print("lerobot peer not measured (set DOCKRL_LEROBOT_PYTHON; libsvtav1 only)")
    print(f"raw decode  {dec['seconds']:7.2f} s, raw encode {enc['seconds']:7.2f} s:"
          f" ingest / max(decode, encode) = {ratio:.2f}")  # fmt: skip
    cores = len(os.sched_getaffinity(0))
    print(f"ingest {fps:.1f} frames/s; {cores} cores, load average {load_start:.1f} at the start,"
          f" {os.getloadavg()[0]:.1f} at the end")  # fmt: skip
    print(f"peak RSS 1x {peak1:.0f} MB, {args.long_factor}x {peak4:.0f} MB "
          f"(ratio {peak4 / peak1:.2f})")  # fmt: skip
    out.update({
        "frames": n1, "codec": args.codec, "workers": args.workers, "repeat": args.repeat,
        "decode_s": round(dec["seconds"], 3), "encode_s": round(enc["seconds"], 3),
        "ingest_s": round(ing["seconds"], 3), "ratio": round(ratio, 3),
        "ingest_fps": round(fps, 1), "cpu_ingest_s": round(ing["cpu_s"], 2),
        "breakdown_s": {k: round(v, 3) for k, v in breakdown.items()},
        "reading_side_s": round(sec["sync"], 3), "cores": cores,
        "load_avg_1m": [round(load_start, 2), round(os.getloadavg()[0], 2)],
        "ingest_long_s": round(ing4["seconds"], 3),
        "peak_rss_mb_1x": round(peak1, 1), "peak_rss_mb_4x": round(peak4, 1),
        "rss_ratio_4x_1x": round(peak4 / peak1, 3),
    })  # fmt: skip
    print(json.dumps(out))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "_child":
        child(sys.argv[2:])
    else:
        main()
