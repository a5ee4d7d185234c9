"""A refine output directory (``DIR``): where a run may go, and its layout.

``DIR/state.json`` holds a run's progress; each arm's iteration lives in
``DIR/arms/<arm>/iteration-<k>/``. :func:`check_out_dir` is the refine form
of the one overwrite rule: a refine run is continued, a missing or empty
directory starts one, anything else is refused unless ``overwrite``
(:func:`check_run_out` adds: never one holding the base dataset or the hub).
Paths kept in the state are relative to ``DIR`` when inside it, so a
finished ``DIR`` can move (the runner renames its stage outputs into place).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from dockrl.errors import OutputExistsError, PipelineError
from dockrl.io.jsonio import read_json as io_read_json
from dockrl.io.outputs import is_nonempty, refuse_overlap

STATE_FILE = "state.json"


def check_out_dir(out_dir: Path | str, overwrite: bool = False) -> Path:
    """``out_dir`` if a run may start or continue there, else :class:`OutputExistsError`.

    A refine run (``state.json``) is continued and a missing or empty
    directory starts one; anything else is refused unless ``overwrite``
    (:meth:`~dockrl.pipeline.refine.loop.Refiner.run` then replaces it).

    >>> check_out_dir("/nonexistent/refine")
    PosixPath('/nonexistent/refine')
    """
    out = Path(out_dir)
    if not overwrite and not (out / STATE_FILE).is_file() and is_nonempty(out):
        msg = f"{out}: already exists and is not a refine run (no {STATE_FILE}); "
        raise OutputExistsError(msg + "pass overwrite=True / --overwrite to replace it")
    return out


def check_resume(recordings: object, overwrite: bool) -> None:
    """PipelineError when a run is both resumed (``recordings``) and replaced (``overwrite``)."""
    if recordings and overwrite:
        msg = "recordings and overwrite=True: give one of them (overwrite starts a new run)"
        raise PipelineError(msg)


def check_run_out(out: Path, overwrite: bool, dataset: Path, hub_root: Path) -> None:
    """:func:`check_out_dir`, and ``overwrite`` must not delete the dataset or the hub
    (nor the current directory, ``/`` or home: :func:`~dockrl.io.outputs.refuse_overlap`)."""
    check_out_dir(out, overwrite)
    if not overwrite or not out.exists():
        return
    where = out.resolve()
    for what, path in (("dataset", dataset), ("hub", hub_root)):
        if path.exists() and where in (path.resolve(), *path.resolve().parents):
            msg = f"{out}: overwrite=True would delete the {what} {path} (it is inside)"
            raise PipelineError(msg)
    refuse_overlap(out, [dataset, hub_root])


def fresh(path: Path) -> Path:
    """``path`` with what is there removed (a leftover of an interrupted run, or --overwrite)."""
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
    return path


def relative(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` when inside it (rows stay valid if DIR moves), else absolute.

    (A relative path outside ``root`` would be read back as inside it.)
    """
    try:
        return str(path.resolve().relative_to(root.resolve()))
    except ValueError:
        return str(path.resolve())


def recording_under(path: Path, out: Path) -> dict[str, str]:
    """``{"recording": path relative to out}`` for a recording the loop wrote itself.

    The refine output directory may be a temporary one renamed afterwards (the
    runner's atomic stage outputs), so an absolute path would go stale; a
    recording given by the user (``--add``) keeps its path as given.
    """
    try:
        return {"recording": Path(path).resolve().relative_to(Path(out).resolve()).as_posix()}
    except ValueError:
        return {}


def iter_dir(out: Path, arm: str, iteration: int) -> Path:
    """``DIR/arms/<arm>/iteration-<k>``.

    >>> iter_dir(Path("run"), "random", 2).as_posix()
    'run/arms/random/iteration-2'
    """
    return out / "arms" / arm / f"iteration-{iteration}"


def read_json(path: Path) -> Any:
    """A JSON file of the run; PipelineError naming it when missing or invalid."""
    return io_read_json(
        path, PipelineError, "refine run file", hint="not a refine output directory?"
    )
