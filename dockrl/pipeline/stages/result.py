"""The result contract every stage function returns.

Each stage's result (``TeleopReport``, ``IngestResult``, ``DiscretizeResult``,
``AugmentResult``, ``TrainResult``, ``EvaluateOutput``, ``CoverageReport``)
is a dataclass whose ``output`` field is the directory written (None for an
evaluation without ``out_dir``) -- the one name for it, no alias -- and whose
``summary`` (a small JSON-able dict: counts, rates, paths) is a field or a
property derived from its other fields.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class StageResult(Protocol):
    """What a stage function returns: where it wrote, and a JSON-able summary."""

    @property
    def output(self) -> Path | None: ...

    @property
    def summary(self) -> dict[str, Any]: ...
