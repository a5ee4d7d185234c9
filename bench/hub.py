"""Benchmark the dataset hub against plain file copies measured in the same run.

A synthetic dataset (``--files`` files of ``--mb`` MiB in total, random
bytes so nothing compresses, plus ``meta/info.json``) is:

* ``copytree``: copied with ``shutil.copytree`` (the baseline: one read and
  one write of every byte);
* ``commit``: committed to an empty hub (hash + copy + fsync per object);
* ``recommit``: committed again after changing one file (dedup: every file
  is re-hashed, one object written);
* ``checkout``: checked out as copies (re-hash while copying);
* ``checkout_link``: checked out as hardlinks (re-hash, no copy);
* ``materialize_cached``: the second ``materialize`` (a directory lookup);
* ``verify``: re-hash everything.

Prints each time and its ratio to ``copytree`` and ends with one JSON line.

    .venv/bin/python bench/hub.py [--mb 64] [--files 16] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from dockrl.datasets.hub.store import Hub


def make_source(root: Path, mb: int, files: int) -> Path:
    """Random-content files under data/ plus a minimal meta/info.json."""
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text('{"codebase_version": "v3.0"}')
    size = mb * 1024 * 1024 // files
    for i in range(files):
        path = root / "data" / f"chunk-{i // 8:03d}" / f"file-{i:03d}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(os.urandom(size))
    return root


def best_of(repeat: int, setup: Callable[[int], None], run: Callable[[int], object]) -> float:
    """Minimum wall time of ``run(i)`` over ``repeat`` runs, each after ``setup(i)``."""
    times = []
    for i in range(repeat):
        setup(i)
        t0 = time.perf_counter()
        run(i)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mb", type=int, default=64)
    parser.add_argument("--files", type=int, default=16)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="dockrl-hub-bench-") as tmp_name:
        tmp = Path(tmp_name)
        src = make_source(tmp / "src", args.mb, args.files)
        nothing: Callable[[int], None] = lambda i: None  # noqa: E731
        results: dict[str, float] = {}

        results["copytree"] = best_of(
            args.repeat, nothing, lambda i: shutil.copytree(src, tmp / f"copy{i}")
        )

        def fresh_hub(i: int) -> None:
            shutil.rmtree(tmp / f"hub{i}", ignore_errors=True)

        results["commit"] = best_of(
            args.repeat,
            fresh_hub,
            lambda i: Hub(tmp / f"hub{i}").commit("bench/ds", src, message="first"),
        )
        hub = Hub(tmp / "hub0")
        hub.commit("bench/ds", src, message="first", allow_empty=True)
        changed = src / "data" / "chunk-000" / "file-000.parquet"

        def touch(i: int) -> None:
            changed.write_bytes(os.urandom(changed.stat().st_size))

        results["recommit"] = best_of(
            args.repeat, touch, lambda i: hub.commit("bench/ds", src, message=f"change {i}")
        )
        results["checkout"] = best_of(
            args.repeat, nothing, lambda i: hub.checkout("bench/ds", tmp / f"co{i}")
        )
        results["checkout_link"] = best_of(
            args.repeat, nothing, lambda i: hub.checkout("bench/ds", tmp / f"ln{i}", link=True)
        )
        hub.materialize("bench/ds")
        results["materialize_cached"] = best_of(
            args.repeat, nothing, lambda i: hub.materialize("bench/ds")
        )
        results["verify"] = best_of(args.repeat, nothing, lambda i: hub.verify())
        objects = sum(1 for _ in hub.objects.iter_all())

    base = results["copytree"]
    ratios = {k: v / base for k, v in results.items()}
    print(f"dataset: {args.mb} MiB in {args.files} files; best of {args.repeat}")
    for name, seconds in results.items():
        print(f"  {name:<20} {seconds * 1000:9.1f} ms   x{ratios[name]:.3f} of copytree")
    print(f"  objects after {args.repeat} one-file changes: {objects}")
    print(
        json.dumps(
            {
                "mb": args.mb,
                "files": args.files,
                "repeat": args.repeat,
                "seconds": results,
                "ratio_to_copytree": ratios,
                "objects": objects,
            }
        )
    )


if __name__ == "__main__":
    main()
