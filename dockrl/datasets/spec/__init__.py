"""The discretize spec: state variables, bins, absent values and the action map.

Front door: :func:`load_spec` (a TOML file, a dict or a preset name) gives a
:class:`SpecBundle` of the :class:`Discretizer` and its :class:`ActionMap`;
the presets live in ``presets/*.toml``. Knows nothing of the LeRobot format.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dockrl._exports import lazy_exports

if TYPE_CHECKING:
    from dockrl.datasets.spec.action_map import ActionMap
    from dockrl.datasets.spec.discretizer import (
        PRESETS,
        Discretizer,
        SpecBundle,
        load_preset,
        load_spec,
    )
    from dockrl.datasets.spec.schema import AbsentFlag, DiscretizerSpec, VariableSpec

#: Each exported name and the module that defines it (imported on first use,
#: so importing one module of the package does not import them all).
_EXPORTS = {
    "PRESETS": "dockrl.datasets.spec.discretizer",
    "Discretizer": "dockrl.datasets.spec.discretizer",
    "SpecBundle": "dockrl.datasets.spec.discretizer",
    "load_preset": "dockrl.datasets.spec.discretizer",
    "load_spec": "dockrl.datasets.spec.discretizer",
    "AbsentFlag": "dockrl.datasets.spec.schema",
    "DiscretizerSpec": "dockrl.datasets.spec.schema",
    "VariableSpec": "dockrl.datasets.spec.schema",
    "ActionMap": "dockrl.datasets.spec.action_map",
}
__all__ = [
    "PRESETS",
    "AbsentFlag",
    "ActionMap",
    "Discretizer",
    "DiscretizerSpec",
    "SpecBundle",
    "VariableSpec",
    "load_preset",
    "load_spec",
]


__getattr__ = lazy_exports(__name__, _EXPORTS)
