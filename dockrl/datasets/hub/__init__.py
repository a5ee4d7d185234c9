"""The hub: every dataset state as a content-addressed, versioned revision.

Front door: :class:`Hub` (commit, checkout, log, diff, tag, verify, gc)
over a directory of objects and revision manifests; :func:`resolve_dataset`
turns a directory or ``org/name[@rev]`` into a dataset directory;
:func:`push` / :func:`pull` talk to the Hugging Face Hub;
:func:`commit_merged` is the hub side of ``dockrl merge``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dockrl._exports import lazy_exports

if TYPE_CHECKING:
    from dockrl.datasets.hub.diff import DatasetDiff, diff_datasets
    from dockrl.datasets.hub.merge import commit_merged, resolve_inputs
    from dockrl.datasets.hub.model import Revision, parse_ref
    from dockrl.datasets.hub.remote import pull, push
    from dockrl.datasets.hub.store import Hub, resolve_dataset

#: Each exported name and the module that defines it (imported on first use,
#: so importing one module of the package does not import them all).
_EXPORTS = {
    "Hub": "dockrl.datasets.hub.store",
    "resolve_dataset": "dockrl.datasets.hub.store",
    "Revision": "dockrl.datasets.hub.model",
    "parse_ref": "dockrl.datasets.hub.model",
    "DatasetDiff": "dockrl.datasets.hub.diff",
    "diff_datasets": "dockrl.datasets.hub.diff",
    "pull": "dockrl.datasets.hub.remote",
    "push": "dockrl.datasets.hub.remote",
    "commit_merged": "dockrl.datasets.hub.merge",
    "resolve_inputs": "dockrl.datasets.hub.merge",
}
__all__ = [
    "DatasetDiff",
    "Hub",
    "Revision",
    "commit_merged",
    "diff_datasets",
    "parse_ref",
    "pull",
    "push",
    "resolve_dataset",
    "resolve_inputs",
]


__getattr__ = lazy_exports(__name__, _EXPORTS)
