"""The CLI's mini-languages: option text -> the typed values the library takes.

Only the command layer parses; library APIs take typed values and their
errors name parameters (``sigma``), these errors name the flags (``--sigma``).
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager

from dockrl.errors import DockrlError, EvaluationError, PipelineError, SpecError, TrainingError


def parse_sigma(text: str) -> float | tuple[float, ...]:
    """``--sigma``: ``"0.85"`` or one value per state variable, ``"0.85,0.85,1.2"``.

    >>> parse_sigma("0.85"), parse_sigma("1, 2")
    (0.85, (1.0, 2.0))
    """
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError as err:
        msg = f"--sigma: expected numbers separated by commas, got {text!r}"
        raise TrainingError(msg) from err
    return values[0] if len(values) == 1 else values


def parse_goal(text: str) -> tuple[int, int]:
    """``--goal``: ``"x,y"`` -> ``(x, y)``.

    >>> parse_goal("12, 24")
    (12, 24)
    """
    try:
        x, y = (int(v) for v in text.split(","))
    except ValueError as err:
        msg = f"--goal: expected two integers x,y, got {text!r}"
        raise EvaluationError(msg) from err
    return (x, y)


def parse_episode_list(text: str | None, flag: str = "--plot-episodes") -> list[int]:
    """``"0,3,5"`` or ranges ``"2-4"`` -> episode indices in the order given, repeats
    dropped; empty or None -> ``[]``. ``flag`` names the option in errors.

    >>> parse_episode_list("0,2, 5")
    [0, 2, 5]
    >>> parse_episode_list("4,1-3,2", "--episodes")
    [4, 1, 2, 3]
    """
    if text is None or not text.strip():
        return []
    out: list[int] = []
    for part in (p.strip() for p in text.split(",")):
        lo, sep, hi = part.partition("-")
        try:
            first = int(lo)
            last = int(hi) if sep else first
        except ValueError as err:
            msg = f"{flag}: {part!r} is not an episode index (like 0,3,5 or 2-4)"
            raise PipelineError(msg) from err
        if first > last:
            msg = f"{flag}: {part!r}: empty range"
            raise PipelineError(msg)
        out.extend(i for i in range(first, last + 1) if i not in out)
    return out


def parse_noise(text: str | None) -> float | dict[str, float] | None:
    """``--noise``: a number (scales the spec's ``[augment.noise].sigma``) or
    ``NAME=SIGMA[,NAME=SIGMA...]`` (per variable, in its units).

    >>> parse_noise("2"), parse_noise("d=0.5, alpha=0.02"), parse_noise(None)
    (2.0, {'d': 0.5, 'alpha': 0.02}, None)
    """
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        pass
    sigma: dict[str, float] = {}
    for part in text.split(","):
        name, sep, value = part.partition("=")
        msg = f"--noise: {part!r}: expected NAME=SIGMA[,NAME=SIGMA...] or a number"
        if not sep or not name.strip():
            raise SpecError(msg)
        try:
            sigma[name.strip()] = float(value)
        except ValueError as err:
            raise SpecError(msg) from err
    return sigma


@contextmanager
def as_flags(names: Mapping[str, str]) -> Iterator[None]:
    """Re-word a library error that names parameters (``names``: parameter -> flag) with
    the flags, so the library alone validates and the CLI still names its options.

    >>> from dockrl.errors import PipelineError
    >>> with as_flags({"plot_episodes": "--plot-episodes", "out_dir": "--out DIR"}):
    ...     raise PipelineError("plot_episodes: needs out_dir for the PNG files")
    Traceback (most recent call last):
    ...
    dockrl.errors.PipelineError: --plot-episodes: needs --out DIR for the PNG files
    """
    try:
        yield
    except DockrlError as err:
        text = str(err)
        param = next((p for p in names if text.startswith(f"{p}: ")), None)
        if param is None:
            raise
        rest = text[len(param) + 2 :]
        for other, flag in names.items():
            rest = re.sub(rf"\b{re.escape(other)}\b", flag, rest)
        raise type(err)(f"{names[param]}: {rest}") from err
