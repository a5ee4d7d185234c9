"""The ``dockrl ...`` command lines and the relative links of README.md and docs/*.md.

Command lines are taken from code blocks (fenced or indented) and inline code
spans; a line with ``[``, ``|`` or ``...`` is a synopsis (its option names are
checked, nothing else). ``check_command`` walks the real click tree: every
subcommand must exist and every option must be one that command (or its
group, whose options may also follow the subcommand) accepts.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import click

from dockrl.cli import app

ROOT = Path(__file__).resolve().parent.parent
PROMPT = re.compile(r"^(?:\$ )?(?:\.venv/bin/|\S*/)?dockrl(?= |$)")
INLINE = re.compile(r"`((?:\.venv/bin/)?dockrl [^`]+)`")
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
HELP = {"-h", "--help"}


def doc_files() -> list[Path]:
    """README.md and every page under docs/."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("**/*.md"))]


@dataclass(frozen=True)
class CommandLine:
    """One ``dockrl ...`` line of a document."""

    path: Path
    line: int
    text: str

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}: {self.text}"


def _strip_comment(text: str) -> str:
    return re.sub(r"\s+#\s.*$", "", text).strip()


def command_lines(path: Path) -> list[CommandLine]:
    """Every dockrl command line of a markdown file."""
    out: list[CommandLine] = []
    lines = path.read_text(encoding="utf-8").splitlines()
    fenced = False
    pending: tuple[int, str] | None = None
    for n, raw in enumerate(lines, 1):
        if raw.lstrip().startswith("```"):
            fenced = not fenced
            continue
        in_block = fenced or raw.startswith("    ")
        text = raw.strip()
        if pending is not None:
            start, acc = pending
            acc += " " + text.rstrip("\\").strip()
            if text.endswith("\\"):
                pending = (start, acc)
            else:
                out.append(CommandLine(path, start, _strip_comment(acc)))
                pending = None
            continue
        if in_block and PROMPT.match(text):
            text = PROMPT.sub("dockrl", text, count=1)
            if text.endswith("\\"):
                pending = (n, text.rstrip("\\").strip())
            else:
                out.append(CommandLine(path, n, _strip_comment(text)))
            continue
        if not in_block:
            for m in INLINE.finditer(raw):
                out.append(CommandLine(path, n, PROMPT.sub("dockrl", m.group(1), count=1)))
    return out


def _options(cmd: click.Command) -> dict[str, bool]:
    names: dict[str, bool] = {}
    for p in cmd.params:
        if isinstance(p, click.Option):
            for name in (*p.opts, *p.secondary_opts):
                names[name] = not (p.is_flag or p.count)
    return names


def _tokens(text: str) -> list[str]:
    try:
        tokens = shlex.split(text)
    except ValueError:
        tokens = text.split()
    out = []
    for tok in tokens:
        tok = tok.strip("[]")
        if tok and tok not in ("...", "…"):  # "dockrl hub …": a synopsis
            out.append(tok)
    return out


def resolve(text: str) -> tuple[list[str], click.Command, list[str]]:
    """(subcommand path, the command, the remaining tokens) of a command line.

    Raises AssertionError naming what does not exist.
    """
    tokens = _tokens(text)
    assert tokens and tokens[0] == "dockrl", text
    cmd: click.Command = app
    names: list[str] = []
    group_opts: dict[str, bool] = {}
    i = 1
    while isinstance(cmd, click.Group) and i < len(tokens):
        tok = tokens[i]
        if tok.startswith("-"):
            name = tok.split("=", 1)[0]
            own = _options(cmd)
            assert name in own or name in HELP or name == "--version", f"{name}: not an option"
            i += 2 if own.get(name) and "=" not in tok else 1
            continue
        alternatives = tok.split("|")  # a synopsis: "table2|table3"
        subs = [cmd.get_command(click.Context(cmd), t) for t in alternatives]
        missing = [t for t, c in zip(alternatives, subs, strict=True) if c is None]
        assert not missing, f"dockrl {' '.join(names)} {missing[0]}: no such command"
        sub = subs[0]
        assert sub is not None
        tok = alternatives[0]
        group_opts.update(_options(cmd))
        names.append(tok)
        cmd = sub
        i += 1
    rest = tokens[i:]
    allowed = {**group_opts, **_options(cmd)}
    for tok in rest:
        if tok.startswith("-") and tok not in ("-", "--") and not re.match(r"^-\d", tok):
            name = tok.split("=", 1)[0]
            assert name in allowed or name in HELP, f"{name}: not an option of {' '.join(names)}"
    return names, cmd, rest


def relative_links(path: Path) -> list[tuple[int, str]]:
    """(line, target) of every relative markdown link outside code."""
    kept = []
    fenced = False
    for raw in path.read_text(encoding="utf-8").splitlines():
        if raw.lstrip().startswith("```"):
            fenced = not fenced
            kept.append("")
            continue
        kept.append("" if fenced or raw.startswith("    ") else raw)
    # inline code may span lines: blank it out, keeping the line breaks
    text = re.sub(r"`[^`]*`", lambda m: re.sub(r"[^\n]", " ", m.group(0)), "\n".join(kept))
    out = []
    for m in LINK.finditer(text):
        target = m.group(1)
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        out.append((text.count("\n", 0, m.start()) + 1, target))
    return out


def anchors(path: Path) -> set[str]:
    """GitHub's anchors of a markdown file's headings (lower case, punctuation dropped,
    spaces to hyphens; a repeated heading gets -1, -2, ...)."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    fenced = False
    for raw in path.read_text(encoding="utf-8").splitlines():
        if raw.lstrip().startswith("```"):
            fenced = not fenced
        if fenced or not raw.startswith("#"):
            continue
        text = raw.lstrip("#").strip().lower()
        slug = re.sub(r"[^\w\- ]", "", text).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out
