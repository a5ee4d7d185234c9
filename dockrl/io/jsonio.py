"""The one reader and the one writer of JSON files, with one-line errors naming the file.

Every JSON file dockrl reads back (the ``meta/*.json`` of a dataset, policy
configs, stage outputs, run state, caches) goes through :func:`read_json`
(any value), :func:`parse_json` (the bytes of a file the caller already
read, e.g. to hash them), :func:`read_json_object` (a top-level object) or
:func:`iter_json_lines` (JSON lines, one value a line, streamed); the caller
names what the file is and picks the :mod:`dockrl.errors` class its users
see. The messages are the same everywhere::

    PATH: no such WHAT (HINT)
    PATH: cannot read the WHAT: REASON
    PATH: line N: not valid JSON: REASON
    PATH: top level: expected a JSON object, got TYPE

:func:`read_json_or_none` is for files whose loss only costs work (a cache, a
run's state): absent or damaged is ``None``. :func:`write_json` writes
atomically (:mod:`dockrl.io.atomic`).

>>> import tempfile
>>> from dockrl.errors import DatasetError
>>> path = Path(tempfile.mkdtemp()) / "x.json"
>>> write_json(path, {"a": 1})
>>> read_json_object(path, DatasetError)
{'a': 1}
>>> read_json(path.with_name("y.json"), DatasetError, "stats file")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
dockrl.errors.DatasetError: .../y.json: no such stats file
>>> _ = path.write_text('{"a": 1,\\n}')
>>> read_json(path, DatasetError)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
dockrl.errors.DatasetError: .../x.json: line 2: not valid JSON: Expecting property name ...
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from dockrl.errors import DockrlError
from dockrl.io.atomic import write_text_atomic
from dockrl.io.textio import read_text_capped


def _read_text(path: Path, what: str, error: type[DockrlError], hint: str) -> str:
    try:
        return read_text_capped(path, what, error)
    except FileNotFoundError as err:
        msg = f"{path}: no such {what}{f' ({hint})' if hint else ''}"
        raise error(msg) from err
    except (OSError, UnicodeDecodeError) as err:  # a directory, a path through a file, ...
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        msg = f"{path}: cannot read the {what}: {reason}"
        raise error(msg) from err


def parse_json(text: str | bytes, where: str, error: type[DockrlError], line: int = 0) -> Any:
    """The JSON value of ``text`` read from ``where`` (a file, or line ``line`` of one)."""
    try:
        return json.loads(text)
    except UnicodeDecodeError as err:
        msg = f"{where}: not UTF-8 text: {err.reason}"
        raise error(msg) from err
    except json.JSONDecodeError as err:
        msg = f"{where}: line {line or err.lineno}: not valid JSON: {err.msg}"
        if not line:
            msg += f" (column {err.colno})"
        raise error(msg) from err


def read_json(
    path: str | Path, error: type[DockrlError], what: str = "JSON file", *, hint: str = ""
) -> Any:
    """The JSON value in ``path``; ``error`` naming the file when missing (with ``hint``
    in parentheses, if given), unreadable or invalid."""
    p = Path(path)
    return parse_json(_read_text(p, what, error, hint), str(p), error)


def read_json_object(
    path: str | Path, error: type[DockrlError], what: str = "JSON file", *, hint: str = ""
) -> dict[str, Any]:
    """The JSON object in ``path``; as :func:`read_json`, and ``error`` if it is not an object."""
    data = read_json(path, error, what, hint=hint)
    if not isinstance(data, dict):
        msg = f"{path}: top level: expected a JSON object, got {type(data).__name__}"
        raise error(msg)
    return data


def read_json_or_none(path: str | Path) -> Any:
    """The JSON value in ``path``, or None when it is absent, unreadable or not JSON."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None


def iter_json_lines(
    path: str | Path, error: type[DockrlError], what: str = "JSON lines file"
) -> Iterator[tuple[int, Any]]:
    """``(line number, value)`` of each non-blank line of ``path``, read as it goes."""
    p = Path(path)
    try:
        fh = p.open(encoding="utf-8")
    except FileNotFoundError as err:
        msg = f"{p}: no such {what}"
        raise error(msg) from err
    except OSError as err:
        msg = f"{p}: cannot read the {what}: {err.strerror or err}"
        raise error(msg) from err
    with fh:
        try:
            for lineno, line in enumerate(fh, start=1):
                if line.strip():
                    yield lineno, parse_json(line, str(p), error, lineno)
        except (OSError, UnicodeDecodeError) as err:
            reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
            msg = f"{p}: cannot read the {what}: {reason}"
            raise error(msg) from err


def write_json(
    path: str | Path,
    obj: Any,
    *,
    indent: int | None = 2,
    sort_keys: bool = False,
    ensure_ascii: bool = True,
    allow_nan: bool = True,
) -> None:
    """Write ``obj`` as JSON (and a final newline) to ``path`` atomically."""
    text = json.dumps(
        obj, indent=indent, sort_keys=sort_keys, ensure_ascii=ensure_ascii, allow_nan=allow_nan
    )
    write_text_atomic(Path(path), text + "\n")
