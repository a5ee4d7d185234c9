"""docs/architecture.md stays short and names only what exists; docstrings cite real tests.

Checked on the page: every backticked ``*.py`` file or ``dir/`` directory (relative to
``dockrl/`` unless it starts with ``dockrl/``, ``tests/``, ``bench/`` or ``scripts/``; a
bare ``name.py`` must exist somewhere under ``dockrl/``), the function named after it
(```io/outputs.py: refuse_existing```), and every dotted ``dockrl.x.y[.Name]``. Checked
in the source: every ``tests/....py`` a docstring or comment names exists.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "dockrl"
PAGE = REPO / "docs" / "architecture.md"
ROOTS = ("dockrl/", "tests/", "bench/", "scripts/", "docs/")


def _defines(path: Path, name: str) -> bool:
    text = path.read_text(encoding="utf-8")
    return (
        re.search(rf"^\s*(def|class)\s+{re.escape(name)}\b|^{re.escape(name)}\s*[:=]", text, re.M)
        is not None
    )


def _file(token: str) -> Path | None:
    """The file or directory ``token`` names, or None if there is none."""
    if token.startswith(ROOTS) or token.rstrip("/") + "/" in ROOTS:
        found = REPO / token
        return found if found.exists() else None
    if "/" not in token.rstrip("/"):
        if token.endswith(".py"):
            return next(iter(sorted(PACKAGE.rglob(token))), None)
        found = PACKAGE / token
        return found if found.exists() else None
    found = PACKAGE / token
    return found if found.exists() else None


def _module(dotted: str) -> str | None:
    """Why ``dockrl.a.b[.Name]`` does not resolve, or None if it does."""
    parts = dotted.split(".")
    for n in range(len(parts), 0, -1):
        stem = PACKAGE.parent.joinpath(*parts[:n])
        path = (
            stem.with_suffix(".py") if stem.with_suffix(".py").is_file() else stem / "__init__.py"
        )
        if path.is_file():
            rest = parts[n:]
            if not rest:
                return None
            if len(rest) == 1 and _defines(path, rest[0]):
                return None
            return f"{dotted}: {'.'.join(rest)} is not defined in {path.relative_to(REPO)}"
    return f"{dotted}: no such module"


def problems(text: str) -> list[str]:
    """What the page ``text`` names that does not exist."""
    found = []
    for token in re.findall(r"`([^`\n]+)`", text):
        for dotted in re.findall(r"(?<![/\w])dockrl(?:\.\w+)+", token):
            why = _module(dotted)
            if why:
                found.append(why)
        head, _, rest = token.partition(": ")
        if " " in head or not re.fullmatch(r"[\w./-]+(\.py|/)", head):
            continue
        path = _file(head)
        if path is None:
            found.append(f"{head}: no such file or directory")
        elif rest and re.fullmatch(r"\w+", rest) and path.is_file() and not _defines(path, rest):
            found.append(f"{head}: {rest} is not defined there")
    return found


def test_the_page_is_short() -> None:
    lines = PAGE.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250, len(lines)


def test_every_module_the_page_names_exists() -> None:
    assert problems(PAGE.read_text(encoding="utf-8")) == []


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("`datasets/sources.py`", "datasets/sources.py: no such file"),
        ("`pipeline/commands/`", "pipeline/commands/: no such file"),
        ("`recording_info.py`", "recording_info.py: no such file"),
        ("`io/outputs.py: refuse_all`", "io/outputs.py: refuse_all is not defined"),
        ("`dockrl.datasets.discretize`", "dockrl.datasets.discretize: discretize is not"),
        ("see `dockrl.io.jsonio.read_jsn`", "read_jsn is not defined"),
        ("`tests/datasets/test_hub.py`", "tests/datasets/test_hub.py: no such file"),
    ],
)
def test_a_stale_name_is_caught(text: str, problem: str) -> None:
    (found,) = problems(text)
    assert problem in found


def test_names_that_exist_pass() -> None:
    text = (
        "`io/outputs.py: refuse_existing`, `datasets/lerobot/`, `sync.py`, "
        "`dockrl.datasets.lerobot.writer.DatasetWriter`, `tests/test_architecture.py`, "
        "`dockrl ingest recordings/ --out data`, `meta/dockrl.json`, `bench/`"
    )
    assert problems(text) == []


def test_docstrings_cite_test_files_that_exist() -> None:
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for cited in re.findall(r"\btests/[\w/]+\.py\b", path.read_text(encoding="utf-8")):
            if not (REPO / cited).is_file():
                missing.append(f"{path.relative_to(REPO)}: {cited}")
    assert missing == []
