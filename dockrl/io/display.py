"""Text from recordings and datasets shown to a person: bidi controls made visible,
Markdown specials escaped.

A recording's strings (topic names, tasks, frame ids, robot types) reach the
pages and reports dockrl writes. A bidirectional control such as U+202E
(right-to-left override) would silently reorder what follows it on screen,
so :func:`mark_controls` replaces each with a visible ``[U+202E]``; and
:func:`markdown_text` escapes what a Markdown viewer would render (emphasis,
links, images, raw HTML), so such a string is shown as the text it is.

>>> mark_controls("abc\u202edef")
'abc[U+202E]def'
>>> markdown_text("*x* [a](javascript:b) <img src=y> [0.4, 0.9]")
'\\\\*x\\\\* [a\\\\](javascript:b) &lt;img src=y&gt; [0.4, 0.9]'
"""

from __future__ import annotations

import re

#: The Unicode bidirectional formatting characters (embeddings, overrides,
#: isolates, marks).
BIDI_CONTROLS = "\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069"
_BIDI = re.compile(f"[{BIDI_CONTROLS}]")
#: Emphasis, code, strikethrough, table cells, and a link or image's ``](`` / ``][``.
_MARKDOWN = re.compile(r"([\\`*_|~]|\](?=[(\[]))")


def mark_controls(text: str) -> str:
    """``text`` with every bidi control shown as ``[U+XXXX]``."""
    return _BIDI.sub(lambda m: f"[U+{ord(m.group()):04X}]", text)


def markdown_text(text: str) -> str:
    """``text`` for a Markdown table cell, title or caption: shown as it is, on one line."""
    text = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    text = _MARKDOWN.sub(r"\\\1", text).replace("\r", " ").replace("\n", " ")
    return mark_controls(text)
