"""Files: the one JSON and TOML reader, the output rule, temporaries beside an output.

Every module of dockrl reads and writes its files through this package:
:func:`read_json_object` (one message format for a missing, unreadable or
malformed file), :func:`read_toml_file` (both through :func:`read_text_capped`:
a size cap on every text input), :func:`refuse_existing` (the one
``--overwrite`` rule) and the ``.NAME.tmp-*`` temporaries that
:func:`move_into_place` renames into place.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from dockrl.io.jsonio import read_json_object
    from dockrl.io.outputs import is_nonempty, refuse_existing, refuse_overlap
    from dockrl.io.temporaries import make_temp_dir, move_into_place, remove_stale
    from dockrl.io.textio import read_text_capped
    from dockrl.io.tomlio import read_toml_file

#: Each exported name and the module that defines it (imported on first use,
#: so importing one module of the package does not import them all).
_EXPORTS = {
    "read_json_object": "dockrl.io.jsonio",
    "read_toml_file": "dockrl.io.tomlio",
    "is_nonempty": "dockrl.io.outputs",
    "refuse_existing": "dockrl.io.outputs",
    "refuse_overlap": "dockrl.io.outputs",
    "make_temp_dir": "dockrl.io.temporaries",
    "move_into_place": "dockrl.io.temporaries",
    "remove_stale": "dockrl.io.temporaries",
    "read_text_capped": "dockrl.io.textio",
}
__all__ = [
    "is_nonempty",
    "make_temp_dir",
    "move_into_place",
    "read_json_object",
    "read_text_capped",
    "read_toml_file",
    "refuse_existing",
    "refuse_overlap",
    "remove_stale",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        msg = f"module {__name__!r} has no attribute {name!r}"
        raise AttributeError(msg)
    return getattr(importlib.import_module(module), name)
