"""Reading a TOML file with a one-line error naming the file.

One reader for the TOML files users write (topic maps, discretizer specs,
pipelines, sweeps); the caller names what the file is and picks the
:mod:`dockrl.errors` class its users see.

>>> import tempfile
>>> from dockrl.errors import ConfigError
>>> path = Path(tempfile.mkdtemp()) / "x.toml"
>>> _ = path.write_text('a = 1')
>>> read_toml_file(path, "sweep", ConfigError)
{'a': 1}
>>> read_toml_file(path.with_name("y.toml"), "sweep", ConfigError)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
dockrl.errors.ConfigError: .../y.toml: no such sweep file
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from dockrl.errors import DockrlError
from dockrl.io.oserrors import what_it_is
from dockrl.io.textio import read_text_capped


def read_toml_file(path: str | Path, what: str, error: type[DockrlError]) -> dict[str, Any]:
    """The table in ``path``; ``error`` naming the file (and ``what`` it is) when it is
    missing (``no such <what> file``), unreadable (``cannot read the <what> file: ...``),
    over the size cap (:func:`~dockrl.io.textio.read_text_capped`) or not TOML
    (``not valid TOML: ...``)."""
    p = Path(path)
    kind = what_it_is(p)
    if kind is not None:  # a fifo would block, a device never end
        msg = f"{p}: {kind}, not a {what} file"
        raise error(msg)
    try:
        text = read_text_capped(p, what, error)
    except FileNotFoundError as err:
        msg = f"{p}: no such {what} file"
        raise error(msg) from err
    except (OSError, UnicodeDecodeError) as err:  # a directory, a path through a file, ...
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        msg = f"{p}: cannot read the {what} file: {reason}"
        raise error(msg) from err
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        msg = f"{p}: not valid TOML: {err}"
        raise error(msg) from err
