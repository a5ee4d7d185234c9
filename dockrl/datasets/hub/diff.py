"""What changed between two dataset states (``dockrl hub diff A B``).

Compares files (by sha256), episodes (added / removed / changed, by the
content of their data rows except the global ``index`` column), frame
counts, the per-feature statistics of ``meta/stats.json`` and, when both
carry ``observation.state_index``, the state coverage: distinct state
indices over the discretizer's ``n_states`` (``meta/dockrl.json``
``"discretizer"``). Reads parquet with pyarrow; videos are compared as
files only.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from dockrl.datasets.hub.objects import FileEntry, sha256_file
from dockrl.datasets.lerobot.info import SIDECAR_PATH, STATS_PATH
from dockrl.datasets.lerobot.sidecar import stored_discretizer
from dockrl.errors import DatasetError, HubError
from dockrl.io.jsonio import read_json_object

STATE_INDEX = "observation.state_index"
#: Statistics whose difference ``b - a`` is reported per feature.
DELTA_STATS = ("mean", "std", "min", "max", "count")
#: Data columns left out of an episode's fingerprint (they shift globally).
_UNSTABLE = ("index",)


@dataclass
class Coverage:
    """Distinct discrete states a dataset visits."""

    distinct: int
    n_states: int | None

    @property
    def fraction(self) -> float | None:
        """``distinct / n_states`` (None without a discretizer spec).

        >>> Coverage(5, 20).fraction
        0.25
        """
        return self.distinct / self.n_states if self.n_states else None


@dataclass
class DatasetDiff:
    """The difference from dataset ``a`` to dataset ``b``."""

    a: str
    b: str
    files_added: list[str] = field(default_factory=list)
    files_removed: list[str] = field(default_factory=list)
    files_changed: list[str] = field(default_factory=list)
    episodes: tuple[int, int] = (0, 0)
    frames: tuple[int, int] = (0, 0)
    episodes_added: list[int] = field(default_factory=list)
    episodes_removed: list[int] = field(default_factory=list)
    episodes_changed: list[int] = field(default_factory=list)
    features_added: list[str] = field(default_factory=list)
    features_removed: list[str] = field(default_factory=list)
    #: feature -> stat -> ``b - a`` (nested lists like the stats; None if shapes differ)
    stats_delta: dict[str, dict[str, Any]] = field(default_factory=dict)
    coverage_a: Coverage | None = None
    coverage_b: Coverage | None = None
    #: states visited in ``b`` but not in ``a``
    new_states: int | None = None

    @property
    def coverage_delta(self) -> float | None:
        """``b``'s coverage fraction minus ``a``'s (None unless both are known).

        >>> d = DatasetDiff("a", "b", coverage_a=Coverage(5, 20), coverage_b=Coverage(8, 20))
        >>> round(d.coverage_delta, 6)
        0.15
        """
        fa = self.coverage_a.fraction if self.coverage_a is not None else None
        fb = self.coverage_b.fraction if self.coverage_b is not None else None
        return None if fa is None or fb is None else fb - fa

    @property
    def identical(self) -> bool:
        """True when no file differs."""
        return not (self.files_added or self.files_removed or self.files_changed)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (coverage with its fraction)."""
        out = asdict(self)
        for key in ("coverage_a", "coverage_b"):
            cov = getattr(self, key)
            out[key] = None if cov is None else {**asdict(cov), "fraction": cov.fraction}
        out["coverage_delta"] = self.coverage_delta
        return out


def tree_files(root: Path) -> dict[str, FileEntry]:
    """Every file under ``root`` (relative posix path → sha256 and size)."""
    out = {}
    for path in sorted(root.rglob("*")):
        if path.is_file():
            sha, size = sha256_file(path)
            out[path.relative_to(root).as_posix()] = FileEntry(sha, size)
    return out


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    return read_json_object(path, HubError)


def read_data(root: Path) -> pa.Table | None:
    """All ``data/**/*.parquet`` rows of a dataset in one table (None if there are none)."""
    tables = []
    for path in sorted((root / "data").rglob("*.parquet")):
        try:
            table = pq.read_table(path, page_checksum_verification=True)
            tables.append(table.replace_schema_metadata(None))
        except (OSError, pa.ArrowException) as err:
            msg = f"{path}: parquet: cannot read ({err})"
            raise HubError(msg) from err
    if not tables:
        return None
    try:
        return pa.concat_tables(tables, promote_options="default")
    except pa.ArrowException as err:
        msg = f"{root}/data: schema: data files disagree ({err})"
        raise HubError(msg) from err


def episode_fingerprints(table: pa.Table, where: str = "data") -> dict[int, tuple[int, str]]:
    """episode_index → (frame count, sha256 of its rows without the global index).

    >>> t = pa.table({"episode_index": [0, 0, 1], "index": [0, 1, 2], "x": [1.0, 2.0, 3.0]})
    >>> {e: n for e, (n, _) in episode_fingerprints(t).items()}
    {0: 2, 1: 1}
    """
    if "episode_index" not in table.column_names:
        msg = f"{where}: episode_index: column missing"
        raise HubError(msg)
    keys = [("episode_index", "ascending")]
    if "frame_index" in table.column_names:
        keys.append(("frame_index", "ascending"))
    table = table.sort_by(keys)
    columns = sorted(c for c in table.column_names if c not in _UNSTABLE)
    episodes = np.asarray(table.column("episode_index").to_numpy(), dtype=np.int64)
    out: dict[int, tuple[int, str]] = {}
    if not len(episodes):
        return out
    starts = np.flatnonzero(np.r_[True, episodes[1:] != episodes[:-1]])
    ends = np.r_[starts[1:], len(episodes)]
    for start, end in zip(starts, ends, strict=True):
        part = table.slice(int(start), int(end - start))
        digest = hashlib.sha256()
        for name in columns:
            digest.update(name.encode())
            digest.update(repr(part.column(name).to_pylist()).encode())
        out[int(episodes[start])] = (int(end - start), digest.hexdigest())
    return out


def _distinct_states(table: pa.Table) -> set[int]:
    values = table.column(STATE_INDEX).combine_chunks()
    while pa.types.is_list(values.type) or pa.types.is_fixed_size_list(values.type):
        values = values.flatten()
    return {int(v) for v in np.unique(values.to_numpy(zero_copy_only=False))}


def _n_states(root: Path, meta: Mapping[str, Any]) -> int | None:

    try:
        disc = stored_discretizer(meta, f"{root}/{SIDECAR_PATH}")
    except DatasetError as err:
        raise HubError(str(err)) from err
    return disc.n_states if disc is not None else None


def _delta(a: Any, b: Any) -> Any:
    try:
        va, vb = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if va.shape != vb.shape:
        return None
    return (vb - va).tolist()


def _stats_delta(sa: Mapping[str, Any], sb: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for feature in sorted(set(sa) & set(sb)):
        fa, fb = sa[feature], sb[feature]
        if not isinstance(fa, Mapping) or not isinstance(fb, Mapping):
            continue
        out[feature] = {s: _delta(fa[s], fb[s]) for s in DELTA_STATS if s in fa and s in fb}
    return out


def diff_datasets(
    a_root: Path,
    b_root: Path,
    *,
    a_label: str | None = None,
    b_label: str | None = None,
    a_files: Mapping[str, FileEntry] | None = None,
    b_files: Mapping[str, FileEntry] | None = None,
) -> DatasetDiff:
    """Compare two dataset directories (``*_files``: known manifests, else hashed)."""
    fa = dict(a_files) if a_files is not None else tree_files(a_root)
    fb = dict(b_files) if b_files is not None else tree_files(b_root)
    diff = DatasetDiff(a=a_label or str(a_root), b=b_label or str(b_root))
    diff.files_added = sorted(set(fb) - set(fa))
    diff.files_removed = sorted(set(fa) - set(fb))
    diff.files_changed = sorted(p for p in set(fa) & set(fb) if fa[p] != fb[p])

    tables = (read_data(a_root), read_data(b_root))
    eps = [
        episode_fingerprints(t, f"{r}/data") if t is not None else {}
        for t, r in zip(tables, (a_root, b_root), strict=True)
    ]
    diff.episodes = (len(eps[0]), len(eps[1]))
    diff.frames = (sum(n for n, _ in eps[0].values()), sum(n for n, _ in eps[1].values()))
    diff.episodes_added = sorted(set(eps[1]) - set(eps[0]))
    diff.episodes_removed = sorted(set(eps[0]) - set(eps[1]))
    diff.episodes_changed = sorted(e for e in set(eps[0]) & set(eps[1]) if eps[0][e] != eps[1][e])

    stats = [_read_json(r / STATS_PATH) for r in (a_root, b_root)]
    diff.features_added = sorted(set(stats[1]) - set(stats[0]))
    diff.features_removed = sorted(set(stats[0]) - set(stats[1]))
    diff.stats_delta = _stats_delta(stats[0], stats[1])

    states: list[set[int] | None] = []
    covs: list[Coverage | None] = []
    for table, root in zip(tables, (a_root, b_root), strict=True):
        if table is None or STATE_INDEX not in table.column_names:
            states.append(None)
            covs.append(None)
            continue
        seen = _distinct_states(table)
        meta = _read_json(root / SIDECAR_PATH)
        states.append(seen)
        covs.append(Coverage(len(seen), _n_states(root, meta)))
    diff.coverage_a, diff.coverage_b = covs
    if states[1] is not None:
        diff.new_states = len(states[1] - (states[0] or set()))
    return diff
