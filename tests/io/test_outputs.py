"""The one overwrite rule (dockrl.io.outputs)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.errors import OutputExistsError
from dockrl.io.outputs import is_nonempty, refuse_existing


def test_empty_or_missing_is_writable_anything_else_is_refused(tmp_path: Path) -> None:
    assert refuse_existing(tmp_path / "absent", False) == tmp_path / "absent"
    (tmp_path / "empty").mkdir()
    assert refuse_existing(tmp_path / "empty", False) == tmp_path / "empty"
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    (tmp_path / "file.json").write_text("{}")
    for name in ("full", "file.json"):
        assert is_nonempty(tmp_path / name)
        with pytest.raises(OutputExistsError, match=rf"{name}: already exists \(pass overwrite"):
            refuse_existing(tmp_path / name, False)
        assert refuse_existing(tmp_path / name, True) == tmp_path / name
    assert (tmp_path / "full" / "x").read_text() == "x"  # the check never touches anything
