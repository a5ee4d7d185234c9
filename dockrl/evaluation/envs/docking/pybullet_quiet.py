"""Import pybullet without its "pybullet build time" banner on stdout.

pybullet prints the banner from C at import time, straight to file
descriptor 1, which would interleave with a command's own output (and
with JSON a user pipes on). The import redirects fd 1 to /dev/null for
that moment only.
"""

from __future__ import annotations

import contextlib
import os
import sys
from types import ModuleType


def import_pybullet() -> ModuleType:
    """``import pybullet`` with the C-level banner swallowed."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            try:
                import pybullet  # noqa: F401  (imported for sys.modules)
            finally:
                with contextlib.suppress(OSError):
                    os.dup2(saved, 1)
    finally:
        os.close(saved)
    module: ModuleType = sys.modules["pybullet"]
    return module
