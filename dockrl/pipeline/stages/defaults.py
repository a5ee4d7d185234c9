"""Stage defaults, read from the one place that sets them.

A stage's defaults live in its config dataclass (``TrainConfig``,
``RefineConfig``, ``TeleopOptions``, ``RefineOptions``, ``IngestOptions``,
``EvaluateOptions``) or in its function's signature (``augment_dataset``). The CLI
options (``dockrl/commands``) and the ``dockrl run`` stage kinds
(``pipeline/run/kinds.py``) read them through :func:`default_of` instead of
repeating the numbers; ``tests/pipeline/stages/test_defaults.py`` checks that
CLI, TOML and library agree for every shared key.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable
from typing import Any


def default_of(source: type | Callable[..., Any], name: str) -> Any:
    """The default of field ``name`` of a dataclass, or of parameter ``name`` of a function.

    >>> from dockrl.pipeline.stages.train import TrainConfig
    >>> default_of(TrainConfig, "trials")
    300
    """
    if dataclasses.is_dataclass(source):
        for f in dataclasses.fields(source):
            if f.name == name:
                if f.default is not dataclasses.MISSING:
                    return f.default
                if f.default_factory is not dataclasses.MISSING:
                    return f.default_factory()
        msg = f"{source.__name__}: no field {name!r} with a default"
        raise KeyError(msg)
    param = inspect.signature(source).parameters.get(name)
    if param is None or param.default is inspect.Parameter.empty:
        msg = f"{getattr(source, '__name__', source)}: no parameter {name!r} with a default"
        raise KeyError(msg)
    return param.default
