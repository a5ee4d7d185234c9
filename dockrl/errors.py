"""The one error hierarchy of dockrl.

Library code raises a subclass of :class:`DockrlError` with a one-line message
that names the file and the field at fault; the CLI catches
:class:`DockrlError`, prints that line and exits with a non-zero code.
Anything else escaping is a bug in dockrl.

Raise in the style ``msg = f"{path}: ..."; raise XError(msg) from err``.
"""

from __future__ import annotations

from pathlib import Path


class DockrlError(Exception):
    """Base of every error dockrl raises on purpose."""


# --- data at rest -----------------------------------------------------------
class DatasetError(DockrlError):
    """A LeRobot dataset cannot be read or written."""


class DatasetVersionError(DatasetError):
    """The dataset's codebase_version is not one dockrl reads (v3.0)."""


class DatasetConsistencyError(DatasetError):
    """The dataset's metadata disagrees with its files (totals, rows, paths)."""


class DatasetIntegrityError(DatasetError):
    """A dataset file differs from its recorded size / SHA-256, or fails a page checksum."""


class DatasetPathError(DatasetError):
    """A data or video path of a dataset leads outside its directory (``..``, absolute, symlink)."""


class FeatureError(DatasetError):
    """A frame or feature does not match the declared features."""


class NotDiscretizedError(DatasetError):
    """A stage needs a discretized dataset (spec + bin columns) and got a raw one."""


class VideoError(DatasetError):
    """Encoding or decoding a video failed."""


class OutputExistsError(DockrlError):
    """A stage's output already exists and is not empty (and overwrite was not asked for)."""


class OutputOverlapError(OutputExistsError):
    """An output would replace an input, the hub, the current directory, ``/`` or home."""


class SourceError(DockrlError):
    """An input recording (MCAP, ROS 1 or ROS 2 bag) cannot be read."""


class McapFormatError(SourceError):
    """Not an MCAP file, empty, truncated or corrupt."""


class BagFormatError(SourceError):
    """A ROS 1 bag, rosbag2 directory or ``.db3`` file is corrupt or not readable."""


class EncodingError(SourceError):
    """A message encoding, schema or image encoding that dockrl cannot decode."""


class LimitError(SourceError):
    """A recording declares a size over a cap (chunk, image): refused before allocating."""


class TopicMapError(SourceError):
    """The topic map is malformed or does not match a recording."""


class SyncError(SourceError):
    """Topics cannot be joined into frames (clock, ages, monotonic times)."""


class SpecError(DockrlError):
    """A discretization or augmentation spec is malformed or does not fit the data."""


class HubError(DockrlError):
    """The versioned dataset hub cannot do what was asked."""


class RevisionNotFoundError(HubError):
    """No repo, branch, tag or revision of that name."""


class HubLockError(HubError):
    """The hub is locked by another process for longer than the timeout."""


class HubCorruptError(HubError):
    """Stored content does not match its hash."""


# --- learning ---------------------------------------------------------------
class TrainingError(DockrlError):
    """Training data or hyperparameters are unusable."""


class PolicyError(DockrlError):
    """A policy artifact cannot be saved, loaded or applied."""


# --- evaluation -------------------------------------------------------------
class EvaluationError(DockrlError):
    """An environment or an evaluation run was configured wrongly."""


class PerceptionError(EvaluationError):
    """The perception pipeline got unusable input."""


class ReportError(EvaluationError):
    """A report (tables, figures) is malformed or cannot be written."""


class TaskFileError(EvaluationError):
    """A task file (docs/tasks.md) is invalid, or its env, hooks or operator misbehave."""


class ViewerError(DockrlError):
    """The dataset viewer (``dockrl view``) cannot be written."""


# --- pipeline ---------------------------------------------------------------
class PipelineError(DockrlError):
    """A pipeline or stage configuration is wrong, or a stage failed."""


class ConfigError(PipelineError):
    """A configuration file (TOML) is malformed; names file and key."""


class ExecutorError(PipelineError):
    """A worker pool or Ray cluster could not run the work."""


class RunsNeeded(PipelineError):
    """A refine loop on a robot paused: the policy has no recorded runs yet."""

    def __init__(self, policy: Path) -> None:
        super().__init__(f"{policy}: no runs of this policy recorded yet")
        self.policy = Path(policy)
