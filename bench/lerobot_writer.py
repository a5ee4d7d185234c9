"""The peer of bench/ingest.py: lerobot 0.4.4's own writer on the same frames, from memory.

Run under the lerobot environment's python (``DOCKRL_LEROBOT_PYTHON``), not
dockrl's; bench/ingest.py starts it in a fresh process per run:

    $DOCKRL_LEROBOT_PYTHON bench/lerobot_writer.py OUT_ROOT N_FRAMES
    $DOCKRL_LEROBOT_PYTHON bench/lerobot_writer.py OUT_ROOT N_FRAMES --from-mcap REC.mcap

``LeRobotDataset.create(..., streaming_encoding=True)`` (libsvtav1, yuv420p,
g=2, crf 30, preset 12: dockrl's settings), one ``add_frame`` per frame of
bench/ingest.py's synthetic scene plus the same state / action / reward /
done columns, ``save_episode``, ``finalize``. Prints one JSON line: seconds
(create to finalize; imports excluded), CPU seconds and frames.

``--from-mcap``: the frames come from the benchmark recording instead, read
and decoded as a user would without dockrl (the ``mcap`` reader with
``mcap-ros2-support``'s decoder, log-time order; every camera message a frame
with the latest state and action; rgb8 bytes to an array), so the figure is
end to end like dockrl's.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch

# torchvision 0.28 registers kernels for ops that the CPU torch build does not
# define; define their schemas first or `import torchvision` fails (as the probe).
_tv_lib = torch.library.Library("torchvision", "DEF")
_tv_lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
_tv_lib.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")

from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ingest import FPS, H, W, frame  # noqa: E402  (bench/ingest.py: numpy only)


def from_memory(n_frames: int) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """bench/ingest.py's frames, from memory."""
    pool = [frame(k) for k in range(60)]  # the frames bench/ingest.py records
    for k in range(n_frames):
        state = np.array([100.0 - k * 0.01, 0.1, -0.1], np.float32)
        yield state, np.array([k % 4], np.int64), pool[k % len(pool)]


def from_mcap(path: str) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The recording's frames, decoded with the mcap reader: what a user writes."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    labels = ["F", "B", "L", "R", "TL", "TR"]
    state = action = None
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, msg in reader.iter_decoded_messages(log_time_order=True):
            if channel.topic == "/perception/state":
                state = np.array([msg.d, msg.phi, msg.alpha], np.float32)
            elif channel.topic == "/teleop/action":
                action = np.array([labels.index(msg.data)], np.int64)
            elif state is not None and action is not None:
                image = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.width, 3)
                yield state, action, image


def main(root: str, n_frames: int, mcap_path: str | None = None) -> None:
    features = {
        "observation.state": {"dtype": "float32", "shape": (3,), "names": ["d", "phi", "alpha"]},
        "action": {"dtype": "int64", "shape": (1,), "names": ["F", "B", "L", "R", "TL", "TR"]},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "observation.images.head": {
            "dtype": "video",
            "shape": (H, W, 3),
            "names": ["height", "width", "channels"],
        },
    }
    frames = from_mcap(mcap_path) if mcap_path else from_memory(n_frames)
    c0 = os.times()
    t0 = time.perf_counter()
    ds = LeRobotDataset.create(
        "dockrl/bench", fps=FPS, features=features, root=root, streaming_encoding=True
    )
    for k, (state, action, image) in enumerate(frames):
        ds.add_frame(
            {
                "observation.state": state,
                "action": action,
                "next.reward": np.array([0.0], np.float32),
                "next.done": np.array([k == n_frames - 1]),
                "observation.images.head": image,
                "task": "bench",
            }
        )
    ds.save_episode()
    ds.finalize()
    n_frames = ds.meta.total_frames
    seconds = time.perf_counter() - t0
    c1 = os.times()
    cpu = (c1.user - c0.user) + (c1.system - c0.system)
    print(json.dumps({"seconds": seconds, "frames": n_frames, "cpu_s": cpu}))


if __name__ == "__main__":
    mcap_arg = sys.argv[4] if len(sys.argv) > 4 and sys.argv[3] == "--from-mcap" else None
    main(sys.argv[1], int(sys.argv[2]), mcap_arg)
