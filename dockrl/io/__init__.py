"""Files: the one JSON and TOML reader, atomic writes, config tables, the output rule.

Every module of dockrl reads and writes its files through this package:
:func:`read_json` / :func:`read_json_object` (one message format for a
missing, unreadable or malformed file) and :func:`write_json` (atomic),
:func:`read_toml_file` (both read through :func:`read_text_capped`: a size cap
on every text input), :func:`write_atomic` / :func:`atomic_file` (the one
write-temporary-then-rename), :class:`Table` / :func:`check_keys` (one message
for an unknown key of a config table), :func:`refuse_existing` (the one
``--overwrite`` rule) and the ``.NAME.tmp-*`` directories that
:func:`move_into_place` renames into place. No module outside this package
calls ``json.load`` on a file or renames a file into place (a test checks).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dockrl._exports import lazy_exports

if TYPE_CHECKING:
    from dockrl.io.atomic import atomic_file, rename_into_place, write_atomic, write_text_atomic
    from dockrl.io.jsonio import (
        iter_json_lines,
        parse_json,
        read_json,
        read_json_object,
        read_json_or_none,
        write_json,
    )
    from dockrl.io.outputs import is_nonempty, refuse_existing, refuse_overlap
    from dockrl.io.table import Table, check_keys
    from dockrl.io.temporaries import make_temp_dir, move_into_place, remove_stale
    from dockrl.io.textio import read_text_capped
    from dockrl.io.tomlio import read_toml_file

#: Each exported name and the module that defines it (imported on first use,
#: so importing one module of the package does not import them all).
_EXPORTS = {
    "atomic_file": "dockrl.io.atomic",
    "rename_into_place": "dockrl.io.atomic",
    "write_atomic": "dockrl.io.atomic",
    "write_text_atomic": "dockrl.io.atomic",
    "iter_json_lines": "dockrl.io.jsonio",
    "parse_json": "dockrl.io.jsonio",
    "read_json": "dockrl.io.jsonio",
    "read_json_object": "dockrl.io.jsonio",
    "read_json_or_none": "dockrl.io.jsonio",
    "write_json": "dockrl.io.jsonio",
    "Table": "dockrl.io.table",
    "check_keys": "dockrl.io.table",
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
    "Table",
    "atomic_file",
    "check_keys",
    "is_nonempty",
    "iter_json_lines",
    "make_temp_dir",
    "move_into_place",
    "parse_json",
    "read_json",
    "read_json_object",
    "read_json_or_none",
    "read_text_capped",
    "read_toml_file",
    "refuse_existing",
    "refuse_overlap",
    "remove_stale",
    "rename_into_place",
    "write_atomic",
    "write_json",
    "write_text_atomic",
]


__getattr__ = lazy_exports(__name__, _EXPORTS)
