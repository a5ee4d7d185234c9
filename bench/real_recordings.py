"""Write docs/real-recordings.md: every corpus input, what was mapped, frames or the error.

    .venv/bin/python bench/real_recordings.py [--out docs/real-recordings.md]

Ingests every input of the third-party corpus (``DOCKRL_REAL_RECORDINGS``, else
``../shared/real-recordings``) in place with its map from tests/corpus_cases.py,
exactly as the corpus tests do, and writes the table (with the ingest's
plausibility warnings); then what ``dockrl inspect --suggest-map`` guesses for
each input; then the corpus's rosbag2 sqlite bags compressed as rosbag2 does
(zstd per file and per message; copies in a temporary directory, never in the
repository) and ingested against the plain bag. The inputs are only read.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dockrl.datasets.lerobot.reader import DatasetReader  # noqa: E402
from dockrl.datasets.recordings.model import find_recordings  # noqa: E402
from dockrl.datasets.recordings.open import open_recording  # noqa: E402
from dockrl.datasets.recordings.topic_map import TopicMap, load_topic_map  # noqa: E402
from dockrl.errors import DockrlError  # noqa: E402
from dockrl.pipeline.stages.ingest import IngestOptions, ingest  # noqa: E402
from tests.conftest import real_recordings_dir  # noqa: E402
from tests.corpus_cases import CASES, Case  # noqa: E402


def _mapped(tm: TopicMap) -> str:
    state = ", ".join(sorted({p.topic for p in tm.state.parts}))
    action = ", ".join(sorted({p.topic for p in tm.action.parts}))
    kind = (
        f"float[{len(tm.action.names)}]" if tm.action.vector else f"{len(tm.action.names)} labels"
    )
    clock = tm.clock_topic or f"{tm.rate_hz:g} Hz"
    out = f"state[{len(tm.state.names)}] `{state}`; action {kind} `{action}`; clock `{clock}`"
    if tm.cameras:
        out += "; cameras " + ", ".join(f"`{c.topic}`" for c in tm.cameras)
    return out


def _row(corpus: Path, rel: str, case: Case, work: Path) -> list[str]:
    path = corpus / rel
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    try:
        with open_recording(path) as rec:
            fmt = rec.format
    except DockrlError:
        fmt = "(not readable)"
    tm = load_topic_map(case.map_path)
    names = "<br>".join(f"`{f.relative_to(corpus)}`" for f in files)
    row = [names, fmt, f"[{case.map}](../tests/corpus_maps/{case.map})", _mapped(tm)]
    try:
        res = ingest([path], case.map_path, work / rel.replace("/", "_"), IngestOptions(workers=0))
    except DockrlError as err:
        message = str(err).replace(str(corpus) + "/", "").replace("|", "\\|")
        return [*row, "error", message]
    reader = DatasetReader(res.output)
    dropped = sum(res.report["summary"]["dropped"].values())
    text = f"{reader.num_frames} frames, {reader.num_episodes} episode(s)"
    text += f", {dropped} dropped" if dropped else ""
    for entry in res.report["files"]:  # topics not decoded with the recording's own definition
        text += "".join(f"; `{t}`: {how}" for t, how in entry["decoded_with"].items())
        text += "".join(f"; `{t}`: {how}" for t, how in entry["cdr_big_endian"].items())
        text += "".join(f"; warning: {c}" for c in entry.get("checks", []))
    text += "".join(f"; warning: {w}" for w in res.report.get("warnings", []))
    text = text.replace(str(corpus) + "/", "").replace(str(ROOT) + "/", "")
    return [*row, "ok", text.replace("|", "\\|")]


def _suggested(corpus: Path, rel: str) -> list[str]:
    """What ``--suggest-map`` guesses for one input (or its one-line error)."""
    import tomllib

    from dockrl.datasets.recordings.inspect import summarize
    from dockrl.datasets.recordings.suggest import suggest_map

    path = corpus / rel
    try:
        data = tomllib.loads(suggest_map([path], [summarize(path)]))
    except DockrlError as err:
        return [f"`{rel}`", "-", "-", "-", str(err).replace(str(path), "").lstrip(": ")]

    def topics(table: dict[str, object]) -> str:
        parts = table.get("sources", [table])
        return ", ".join(f"`{p['topic']}`" for p in parts)  # type: ignore[index, union-attr]

    return [f"`{rel}`", f"`{data['clock']['topic']}`", topics(data["state"]),
            topics(data["action"]), "ok"]  # fmt: skip


def _compressed(corpus: Path, work: Path) -> list[list[str]]:
    """The corpus's sqlite bags compressed per file and per message, ingested."""
    import shutil

    from tests.ros_builders import compress_bag_files, compress_db3_messages

    rows = []
    for rel in sorted(r for r in CASES if r.startswith("ros2-db3-") and CASES[r].error is None):
        plain = ingest(
            [corpus / rel], CASES[rel].map_path, work / "plain" / rel, IngestOptions(workers=0)
        )
        want = DatasetReader(plain.output).table(["observation.state", "action"]).to_pylist()
        for mode, pack in (("file", compress_bag_files), ("message", compress_db3_messages)):
            bag = work / mode / rel
            shutil.copytree(corpus / rel, bag)
            pack(bag)
            res = ingest(
                [bag], CASES[rel].map_path, work / f"{mode}-ds" / rel, IngestOptions(workers=0)
            )
            got = DatasetReader(res.output).table(["observation.state", "action"]).to_pylist()
            same = "identical" if got == want else "DIFFERENT"
            rows.append([f"`{rel}`", f"zstd ({mode})", str(len(got)), same])
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "real-recordings.md")
    args = ap.parse_args()
    corpus = real_recordings_dir()
    if corpus is None:
        sys.exit("no corpus: set DOCKRL_REAL_RECORDINGS")
    inputs = sorted(str(p.relative_to(corpus)) for p in find_recordings([corpus]))
    missing = sorted(set(inputs) - set(CASES))
    if missing:
        sys.exit(f"corpus inputs without a case in tests/corpus_cases.py: {missing}")
    with tempfile.TemporaryDirectory() as tmp:
        rows = [_row(corpus, rel, CASES[rel], Path(tmp)) for rel in inputs]
        packed = _compressed(corpus, Path(tmp) / "compressed")
    guesses = [_suggested(corpus, rel) for rel in inputs]
    ok = sum(r[4] == "ok" for r in rows)
    lines = [
        "# The third-party recordings corpus through `dockrl ingest`",
        "",
        "<!-- generated by bench/real_recordings.py; do not edit by hand -->",
        "",
        f"Every input of the corpus (`../shared/real-recordings`, described in its SOURCES.md:"
        f" {sum(len(r[0].split('<br>')) for r in rows)} files, {len(rows)} inputs — a bag"
        " directory is one input) ingested in place with its topic map from"
        " `tests/corpus_maps/` (the cases of `tests/corpus_cases.py`, run by"
        " `tests/pipeline/stages/test_ingest_corpus.py`; the datasets that are written load"
        " in lerobot 0.4.4 in `tests/datasets/test_lerobot_interop.py`).",
        f"{ok} inputs ingest; {len(rows) - ok} fail with a one-line error naming the file and"
        " the reason (exit code 1, nothing written). A topic decoded with a definition that"
        " is not the recording's own (a ROS 2 typestore's, a rebuilt service event) or whose"
        " CDR header says big-endian is named after the frames, as in the ingest report's"
        " `decoded_with` and `cdr_big_endian`. Regenerate with"
        " `.venv/bin/python bench/real_recordings.py`.",
        "",
        "| files | format | map | mapped | outcome | frames written / error |",
        "|---|---|---|---|---|---|",
        *("| " + " | ".join(r) + " |" for r in rows),
        "",
        "## What `dockrl inspect --suggest-map` guesses",
        "",
        f"{sum(g[4] == 'ok' for g in guesses)} of {len(guesses)} inputs get a skeleton"
        " (the rules: [topic-map.md](topic-map.md#starting-from-a-recording-dockrl-inspect));"
        " the others a one-line error, never a traceback (`tests/datasets/recordings/"
        "test_suggest_table.py`).",
        "",
        "| input | clock | state | action | outcome |",
        "|---|---|---|---|---|",
        *("| " + " | ".join(g) + " |" for g in guesses),
        "",
        "## Compressed copies of the sqlite bags",
        "",
        "Each rosbag2 sqlite bag of the corpus, copied to a temporary directory and"
        " compressed as rosbag2 specifies (file mode: every storage file one zstd stream"
        " `NAME.zstd`, listed so in `metadata.yaml`; message mode: every payload one zstd"
        " frame; `tests/ros_builders.py`), then ingested with the same map: state and action"
        " compared with the plain bag's dataset.",
        "",
        "| bag | compression | frames | state and action vs the plain bag |",
        "|---|---|---|---|",
        *("| " + " | ".join(r) + " |" for r in packed),
        "",
    ]
    args.out.write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {args.out} ({ok}/{len(rows)} inputs ingest)")


if __name__ == "__main__":
    main()
