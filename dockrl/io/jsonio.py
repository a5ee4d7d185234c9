"""Reading a JSON object file with a one-line error naming the file.

One reader for the JSON sidecars and reports dockrl reads back (the
``meta/dockrl.json`` sidecar, stats, stage outputs); the caller picks the
:mod:`dockrl.errors` class its users see.

>>> import tempfile
>>> from dockrl.errors import DatasetError
>>> path = Path(tempfile.mkdtemp()) / "x.json"
>>> _ = path.write_text('{"a": 1}')
>>> read_json_object(path, DatasetError)
{'a': 1}
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dockrl.errors import DockrlError
from dockrl.io.textio import read_text_capped


def read_json_object(path: Path, error: type[DockrlError]) -> dict[str, Any]:
    """The JSON object in ``path``; ``error`` naming the file if unreadable, over the size
    cap (:func:`~dockrl.io.textio.read_text_capped`) or not an object."""
    try:
        data = json.loads(read_text_capped(path, "JSON", error))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        msg = f"{path}: json: cannot parse ({err})"
        raise error(msg) from err
    if not isinstance(data, dict):
        msg = f"{path}: top level: expected a JSON object, got {type(data).__name__}"
        raise error(msg)
    return data
