"""Reading a text input with a size cap, so ``--topic-map /dev/zero`` is one line.

Every text file a user hands dockrl (topic maps, specs, pipelines, task
files, JSON sidecars and reports) is read through :func:`read_text_capped`:
at most ``limit`` bytes (default :data:`TEXT_LIMIT_MB` MiB, far above any
real one) are read, never the whole of an endless or huge input, and the
error names the file and the cap.

>>> import tempfile
>>> from dockrl.errors import ConfigError
>>> path = Path(tempfile.mkdtemp()) / "x.toml"
>>> _ = path.write_text("a = 1")
>>> read_text_capped(path, "sweep", ConfigError)
'a = 1'
>>> read_text_capped(path, "sweep", ConfigError, limit=3)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
dockrl.errors.ConfigError: .../x.toml: sweep: larger than 3 bytes, not read further ...
"""

from __future__ import annotations

from pathlib import Path

from dockrl.errors import DockrlError

#: Default cap on a text input (MiB).
TEXT_LIMIT_MB = 64
_BLOCK = 1 << 20


def _size(limit: int) -> str:
    return f"{limit // 2**20} MiB" if limit >= 2**20 else f"{limit} bytes"


def read_text_capped(
    path: str | Path,
    what: str,
    error: type[DockrlError],
    *,
    limit: int = TEXT_LIMIT_MB * 2**20,
) -> str:
    """The UTF-8 text of ``path``, reading at most ``limit`` bytes.

    OSError and UnicodeDecodeError pass through (the callers name them);
    an input over the cap raises ``error`` naming the file and the cap.
    """
    p = Path(path)
    parts: list[bytes] = []
    total = 0
    with p.open("rb") as fh:  # in blocks: memory follows the input, not the cap
        while total <= limit and (block := fh.read(min(_BLOCK, limit + 1 - total))):
            parts.append(block)
            total += len(block)
    data = b"".join(parts)
    if len(data) > limit:
        msg = f"{p}: {what}: larger than {_size(limit)}, not read further (is it the right file?)"
        raise error(msg)
    return data.decode("utf-8")
