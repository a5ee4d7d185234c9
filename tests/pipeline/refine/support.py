"""Small discretized datasets for the refine tests."""

from __future__ import annotations

import numpy as np

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.datasets.spec.discretizer import Discretizer

DISC = Discretizer.integer_grid({"x": (0, 4), "y": (0, 4)})
FEATS = {
    "observation.state": Feature("float32", (2,), ["x", "y"]),
    "action": Feature("int64", (1,), ["a", "b"]),
    "observation.state_index": Feature("int64", (1,)),
}


def small_dataset(root, cells, task="dock", source="a.mcap"):
    episodes = []
    for ep_cells in cells:
        states = np.asarray(ep_cells, dtype=np.float32)
        index = DISC.transform(states)[1].reshape(-1, 1)
        cols = {
            "observation.state": states,
            "action": np.zeros((len(states), 1), dtype=np.int64),
            "observation.state_index": index.astype(np.int64),
        }
        episodes.append((cols, task))
    meta = {
        "discretizer": DISC.to_dict(),
        "actions": ["a", "b"],
        "episodes": {str(i): {"source_file": f"{source}#{i}"} for i in range(len(cells))},
        "lineage": {"parent": "x"},
    }
    return write_dataset(root, episodes, fps=10, features=FEATS, metadata=meta)
