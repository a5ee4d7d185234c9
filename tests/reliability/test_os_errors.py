"""Every OSError a user can cause is one line: disk full, name too long, permission
denied, a fifo or a device given as a file.

Each probe runs the CLI and asserts the one line (naming the output or input the
user gave, never a temporary), exit 1, and that nothing is left looking valid.
Disk full is probed twice: on a real small tmpfs where one can be mounted (root
here; skipped elsewhere, with the reason), and with the write at each stage
monkeypatched to raise ENOSPC (always).
"""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from dockrl.cli import main
from tests.mcap_builders import docking_messages, topic_map_toml, write_ros2

ENOSPC_LINE = "no space left on the device (errno 28, ENOSPC)"


def one_line(argv: list[object], capsys: pytest.CaptureFixture[str]) -> str:
    """The one stderr line of ``dockrl ARGV``, which must exit 1."""
    with pytest.raises(SystemExit) as exit_:
        main([str(a) for a in argv])
    assert exit_.value.code == 1
    lines = [x for x in capsys.readouterr().err.strip().splitlines() if x and "━" not in x]
    assert len(lines) == 1, lines
    return lines[0]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("recs")
    (root / "recs").mkdir()
    for i in range(3):
        write_ros2(root / "recs" / f"r{i}.mcap", docking_messages(40))
    (root / "map.toml").write_text(topic_map_toml("ros2"))
    return root / "recs", root / "map.toml"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory, recordings: tuple[Path, Path]) -> Path:
    out = tmp_path_factory.mktemp("ds") / "ds"
    recs, tmap = recordings
    main(["ingest", str(recs), "--topic-map", str(tmap), "--out", str(out), "--workers", "0"])
    return out


def ingest_args(recordings: tuple[Path, Path], out: Path, *extra: object) -> list[object]:
    recs, tmap = recordings
    return ["ingest", recs, "--topic-map", tmap, "--out", out, "--workers", "0", *extra]


def enospc(*args: Any, **kwargs: Any) -> None:
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir()) if parent.is_dir() else []


# --- disk full on a real file system -------------------------------------------
@pytest.fixture
def small_fs(tmp_path: Path) -> Iterator[Path]:
    """A 64 KiB tmpfs, or a skip saying why none can be mounted here."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root (the monkeypatched ENOSPC tests run)")
    made = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
        check=False,
    )
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


@pytest.mark.parametrize("workers", ["0", "2"])
def test_ingest_onto_a_full_tmpfs_is_one_line_and_leaves_nothing(
    small_fs: Path,
    recordings: tuple[Path, Path],
    capsys: pytest.CaptureFixture[str],
    workers: str,
) -> None:
    out = small_fs / "ds"
    args = ingest_args(recordings, out)
    args[args.index("--workers") + 1] = workers
    line = one_line(args, capsys)
    assert line == f"dockrl: error: {out}: {ENOSPC_LINE}"
    assert leftovers(small_fs) == []  # no dataset, no temporary, no report


def test_view_onto_a_full_tmpfs_is_one_line_and_leaves_no_page(
    small_fs: Path, dataset: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = small_fs / "v"
    filler = small_fs / "filler"  # fill it, then free 8 KiB: the video will not fit
    with pytest.raises(OSError), filler.open("wb") as fh:
        while True:
            fh.write(b"\0" * 4096)
            fh.flush()
    os.truncate(filler, max(0, filler.stat().st_size - 8192))
    line = one_line(["view", dataset, "--out", out, "--copy-videos"], capsys)
    assert line == f"dockrl: error: {out}: {ENOSPC_LINE}"
    assert not (out / "index.html").exists()
    assert leftovers(small_fs) == ["filler", "v"]


# --- disk full at each write (monkeypatched) ------------------------------------
@pytest.mark.parametrize(
    "target",
    [
        "pyarrow.parquet.ParquetWriter.write_table",  # the data file writer
        "dockrl.datasets.lerobot.writer.write_info",  # finalize's last file
        "dockrl.datasets.lerobot._episode_index.write_episodes",  # finalize's episodes table
    ],
)
def test_disk_full_while_writing_a_dataset_is_one_line(
    tmp_path: Path,
    recordings: tuple[Path, Path],
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    target: str,
) -> None:
    assert callable(pq.ParquetWriter.write_table)
    monkeypatch.setattr(target, enospc)
    out = tmp_path / "ds"
    line = one_line(ingest_args(recordings, out), capsys)
    assert line == f"dockrl: error: {out}: {ENOSPC_LINE}"
    assert leftovers(tmp_path) == []


def test_disk_full_writing_the_report_leaves_the_dataset_and_no_report(
    tmp_path: Path,
    recordings: tuple[Path, Path],
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import dockrl.io.atomic as atomic

    real = atomic.atomic_file
    report = tmp_path / "rep.json"

    def full(path: Any, *args: Any, **kwargs: Any) -> Any:
        if Path(path) == report:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(atomic, "atomic_file", full)
    out = tmp_path / "ds"
    line = one_line(ingest_args(recordings, out, "--report", report), capsys)
    assert line == f"dockrl: error: {report}: {ENOSPC_LINE}"
    assert not report.exists() and (out / "meta" / "info.json").is_file()


def test_disk_full_in_view_is_one_line_and_the_rerun_replaces_the_leftovers(
    tmp_path: Path,
    dataset: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    out = tmp_path / "v"
    assert main(["view", str(dataset), "--out", str(out)]) in (None, 0)
    assert (out / "index.html").is_file()
    with monkeypatch.context() as m:
        m.setattr("dockrl.viewer.page.shutil.copyfile", enospc)
        line = one_line(["view", dataset, "--out", out, "--copy-videos"], capsys)
    assert line == f"dockrl: error: {out}: {ENOSPC_LINE}"
    assert not (out / "index.html").exists()  # the old page went first: none points nowhere
    capsys.readouterr()
    main(["view", str(dataset), "--out", str(out), "--copy-videos"])
    assert "viewer:" in capsys.readouterr().out
    assert (out / "index.html").is_file() and any((out / "videos").rglob("*.mp4"))


# --- name too long, permission denied -------------------------------------------
def test_a_name_too_long_is_one_line_naming_the_output(
    tmp_path: Path, recordings: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    for length in (250, 300):  # the temporary's name is too long / the name itself is
        out = tmp_path / ("n" * length)
        line = one_line(ingest_args(recordings, out), capsys)
        assert line == f"dockrl: error: {out}: file name too long (errno 36, ENAMETOOLONG)"
    assert leftovers(tmp_path) == []


@pytest.fixture
def unwritable(tmp_path: Path) -> Iterator[tuple[Path, str]]:
    """A directory no file can be created in: mode 0555 (a user), else a read-only
    tmpfs (root ignores modes); the expected reason."""
    if os.geteuid() != 0:
        d = tmp_path / "ro"
        d.mkdir(mode=0o555)
        yield d, "permission denied (errno 13, EACCES)"
        d.chmod(0o755)
        return
    d = tmp_path / "ro"
    d.mkdir()
    made = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "ro,size=16k", "tmpfs", str(d)],
        capture_output=True,
        text=True,
        check=False,
    )
    if made.returncode != 0:
        pytest.skip(f"root, and cannot mount a read-only tmpfs: {made.stderr.strip()}")
    try:
        yield d, "read-only file system (errno 30, EROFS)"
    finally:
        subprocess.run(["umount", "-l", str(d)], check=False)


def test_an_unwritable_output_is_one_line(
    unwritable: tuple[Path, str],
    recordings: tuple[Path, Path],
    dataset: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    parent, reason = unwritable
    line = one_line(ingest_args(recordings, parent / "ds"), capsys)
    assert line.startswith(f"dockrl: error: {parent}") and line.endswith(reason)
    line = one_line(["view", dataset, "--out", parent / "v"], capsys)
    assert line == f"dockrl: error: {parent / 'v'}: {reason}"
    line = one_line(["train", dataset, "--out", parent / "p"], capsys)
    assert line.endswith(reason) or "not discretized" in line  # refused before any write
    assert leftovers(parent) == []


# --- fifos and devices ------------------------------------------------------------
def test_fifos_and_devices_say_what_they_are(
    tmp_path: Path,
    recordings: tuple[Path, Path],
    dataset: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    recs, tmap = recordings
    out = tmp_path / "x"
    for argv, expected in [
        (["ingest", fifo, "--topic-map", tmap, "--out", out], f"{fifo}: a fifo, not a recording"),
        (
            ["ingest", "/dev/zero", "--topic-map", tmap, "--out", out],
            "/dev/zero: a character device",
        ),
        (["ingest", recs, "--topic-map", fifo, "--out", out], f"{fifo}: a fifo, not a topic map"),
        (["ingest", recs, "--topic-map", "/dev/zero", "--out", out], "/dev/zero: a character"),
        (["discretize", dataset, "--spec", fifo, "--out", out], f"{fifo}: a fifo, not a spec"),
        (["view", fifo], f"{fifo}: dataset: a fifo, not a dataset directory"),
        (["train", "/dev/zero", "--out", out], "/dev/zero: dataset: a character device"),
    ]:
        line = one_line(argv, capsys)
        assert expected in line, (argv, line)
        assert "no such file" not in line
    assert not out.exists()


def test_video_path_out_of_the_dataset_is_one_line_for_copy_videos(
    tmp_path: Path, dataset: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ds = tmp_path / "ds"
    shutil.copytree(dataset, ds)
    shutil.copytree(dataset / "videos", tmp_path / "outside")
    info = ds / "meta" / "info.json"
    text = info.read_text(encoding="utf-8")
    info.write_text(text.replace('"videos/{video_key}', '"videos/../../outside/{video_key}'))
    line = one_line(["view", ds, "--out", tmp_path / "v", "--copy-videos"], capsys)
    assert f"{ds}/meta/info.json: video_path: " in line and "climbs out of the dataset" in line
    assert not (tmp_path / "v" / "index.html").exists()
    assert not (tmp_path / "v" / "videos").exists()


@pytest.mark.parametrize(
    "variant",
    ["bom-ff-fe", "latin-1 key", "utf-16", "cut multibyte", "lone surrogate"],
)
def test_an_info_json_that_is_not_utf8_is_one_line(
    tmp_path: Path, dataset: Path, capsys: pytest.CaptureFixture[str], variant: str
) -> None:
    ds = tmp_path / "ds"
    shutil.copytree(dataset, ds)
    info = ds / "meta" / "info.json"
    good = info.read_bytes()
    bad = {
        "bom-ff-fe": b"\xff\xfe" + good,
        "latin-1 key": good.replace(b'"fps"', b'"f\xe9ps"', 1),
        "utf-16": good.decode("utf-8").encode("utf-16"),
        "cut multibyte": good[:-2] + b"\xe2\x82",
        "lone surrogate": good.replace(b'"fps"', b'"\xed\xa0\x80"', 1),
    }[variant]
    info.write_bytes(bad)
    for argv in (
        ["view", ds, "--out", tmp_path / "v"],
        ["discretize", ds, "--spec", "dock-forward", "--out", tmp_path / "d"],
    ):
        line = one_line(argv, capsys)
        assert line.startswith(f"dockrl: error: {info}: ") and "utf-8" in line.lower(), line
    assert not (tmp_path / "v" / "index.html").exists() and not (tmp_path / "d").exists()
