"""Recordings: MCAP files and ROS 1 / ROS 2 bags read as one stream of messages.

Front door: :func:`open_recording` picks the reader from the content
(:class:`McapSource`, :class:`Rosbag2`, :class:`Ros1Bag`, all
:class:`Recording`); :func:`load_topic_map` reads what makes the state,
action and cameras; :func:`sync_frames` joins the topics into frames;
:func:`get_field` / :func:`decode_image` read a message's fields and
images whatever it came from; :func:`summarize` and :func:`suggest_map` are
``dockrl inspect``. Knows nothing of the LeRobot format.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dockrl._exports import lazy_exports

if TYPE_CHECKING:
    from dockrl.datasets.recordings.inspect import (
        RecordingSummary,
        format_summary,
        inspect_json,
        summarize,
    )
    from dockrl.datasets.recordings.mcap import McapSource
    from dockrl.datasets.recordings.messages import decode_image, get_field
    from dockrl.datasets.recordings.model import (
        ChannelInfo,
        Recording,
        SourceMessage,
        find_recordings,
    )
    from dockrl.datasets.recordings.open import open_recording, recording_kind
    from dockrl.datasets.recordings.rosbag import Ros1Bag, Rosbag2
    from dockrl.datasets.recordings.suggest import suggest_map
    from dockrl.datasets.recordings.sync import SyncedFrame, SyncStats, sync_frames
    from dockrl.datasets.recordings.topic_map import TopicMap, load_topic_map, parse_topic_map

#: Each exported name and the module that defines it (imported on first use,
#: so importing one module of the package does not import them all).
_EXPORTS = {
    "ChannelInfo": "dockrl.datasets.recordings.model",
    "Recording": "dockrl.datasets.recordings.model",
    "SourceMessage": "dockrl.datasets.recordings.model",
    "find_recordings": "dockrl.datasets.recordings.model",
    "open_recording": "dockrl.datasets.recordings.open",
    "recording_kind": "dockrl.datasets.recordings.open",
    "McapSource": "dockrl.datasets.recordings.mcap",
    "Ros1Bag": "dockrl.datasets.recordings.rosbag",
    "Rosbag2": "dockrl.datasets.recordings.rosbag",
    "decode_image": "dockrl.datasets.recordings.messages",
    "get_field": "dockrl.datasets.recordings.messages",
    "TopicMap": "dockrl.datasets.recordings.topic_map",
    "load_topic_map": "dockrl.datasets.recordings.topic_map",
    "parse_topic_map": "dockrl.datasets.recordings.topic_map",
    "SyncStats": "dockrl.datasets.recordings.sync",
    "SyncedFrame": "dockrl.datasets.recordings.sync",
    "sync_frames": "dockrl.datasets.recordings.sync",
    "RecordingSummary": "dockrl.datasets.recordings.inspect",
    "format_summary": "dockrl.datasets.recordings.inspect",
    "inspect_json": "dockrl.datasets.recordings.inspect",
    "summarize": "dockrl.datasets.recordings.inspect",
    "suggest_map": "dockrl.datasets.recordings.suggest",
}
__all__ = [
    "ChannelInfo",
    "McapSource",
    "Recording",
    "RecordingSummary",
    "Ros1Bag",
    "Rosbag2",
    "SourceMessage",
    "SyncStats",
    "SyncedFrame",
    "TopicMap",
    "decode_image",
    "find_recordings",
    "format_summary",
    "get_field",
    "inspect_json",
    "load_topic_map",
    "open_recording",
    "parse_topic_map",
    "recording_kind",
    "suggest_map",
    "summarize",
    "sync_frames",
]


__getattr__ = lazy_exports(__name__, _EXPORTS)
