"""Record docking episodes as ROS 2 MCAP files, as a real robot would log them.

Everything goes through the official ROS 2 MCAP writer
(:class:`mcap_ros2.writer.Writer`) with the ``ros2msg`` definitions below, so
``dockrl ingest`` reads simulated demonstrations exactly like robot logs.

Topics (one MCAP file per episode):

==========================  ==================================  ===========================
topic                       schema                              when
==========================  ==================================  ===========================
``/camera/image_raw``       ``sensor_msgs/msg/Image`` (rgb8)    each step (rendered only)
``/docking/state``          ``dockrl_msgs/msg/<Env>State``      each step, before the action
``/ground_truth/pose``      ``geometry_msgs/msg/Pose2D``        each step (ceiling camera)
``/cmd/action``             ``std_msgs/msg/String``             each step: F B L R TL TR
``/docking/docked``         ``std_msgs/msg/Bool``               after each action
==========================  ==================================  ===========================

Within a step the log times are ordered image < state = pose < action <
docked, so an as-of join on the action topic picks the state perceived just
before the command (docs/architecture.md, frame semantics).

>>> print(state_msgdef(["d", "phi"]).splitlines()[1])
float64 d
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError

#: Separator between the main definition and its dependencies (ROS 2 ros2msg bundles).
_SEP = "=" * 80

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"


def _bundle(main: str, deps: Mapping[str, str]) -> str:
    parts = [main.rstrip("\n")]
    for name, text in deps.items():
        parts.append(f"{_SEP}\nMSG: {name}\n{text.rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


_HEADER_DEPS = {"std_msgs/Header": _HEADER, "builtin_interfaces/Time": _TIME}

IMAGE_MSGDEF = _bundle(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
    "uint8 is_bigendian\nuint32 step\nuint8[] data\n",
    _HEADER_DEPS,
)
POSE2D_MSGDEF = "float64 x\nfloat64 y\nfloat64 theta\n"
STRING_MSGDEF = "string data\n"
BOOL_MSGDEF = "bool data\n"


def state_msgdef(names: Sequence[str]) -> str:
    """The ros2msg text of a state message: a header and one float64 per name.

    Absent landmarks are logged as NaN, as the perception publishes them.
    """
    body = "std_msgs/Header header\n" + "".join(f"float64 {n}\n" for n in names)
    return _bundle(body, _HEADER_DEPS)


@dataclass(frozen=True)
class Topics:
    """Topic names of a recording (the topic map written beside it uses them)."""

    image: str = "/camera/image_raw"
    state: str = "/docking/state"
    pose: str = "/ground_truth/pose"
    action: str = "/cmd/action"
    docked: str = "/docking/docked"


#: Offsets (ns) inside one step, so log-time order is image < state < action < docked.
_OFF_IMAGE = 0
_OFF_STATE = 1_000_000
_OFF_ACTION = 2_000_000


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}


class EpisodeRecorder:
    """Write one episode to an MCAP file; a context manager.

    Parameters
    ----------
    path:
        The ``.mcap`` file to create (its parent must exist).
    state_type:
        ROS type name of the state message, e.g. ``dockrl_msgs/msg/DockForwardState``.
    state_names:
        Field names of the state (``d``, ``phi``, ``alpha`` ...).
    step_period_s:
        Simulated time between action commands.
    start_ns:
        Log time of the first step (default: 2026-01-01T00:00:00Z).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        state_type: str,
        state_names: Sequence[str],
        step_period_s: float = 0.5,
        start_ns: int = 1_767_225_600 * 1_000_000_000,
        topics: Topics | None = None,
        frame_id: str = "camera",
    ) -> None:
        from mcap_ros2.writer import Writer  # heavy import kept local

        if not state_names:
            msg = f"{path}: state_names: need at least one state field"
            raise EvaluationError(msg)
        if step_period_s <= 0.003:
            msg = f"{path}: step_period_s: must exceed 3 ms, got {step_period_s}"
            raise EvaluationError(msg)
        self.path = Path(path)
        self.topics = topics or Topics()
        self.state_names = list(state_names)
        self._period_ns = round(step_period_s * 1e9)
        self._t0 = int(start_ns)
        self._frame_id = frame_id
        self._step = 0
        try:
            self._fh = self.path.open("wb")
        except OSError as err:
            msg = f"{path}: cannot create recording: {err.strerror}"
            raise EvaluationError(msg) from err
        self._writer = Writer(self._fh)
        self._image_schema: Any = None
        self._state_schema = self._writer.register_msgdef(
            state_type, state_msgdef(self.state_names)
        )
        self._pose_schema = self._writer.register_msgdef("geometry_msgs/msg/Pose2D", POSE2D_MSGDEF)
        self._action_schema = self._writer.register_msgdef("std_msgs/msg/String", STRING_MSGDEF)
        self._bool_schema = self._writer.register_msgdef("std_msgs/msg/Bool", BOOL_MSGDEF)
        self._closed = False

    @property
    def n_steps(self) -> int:
        """Number of steps recorded so far."""
        return self._step

    def _t(self, offset: int) -> int:
        return self._t0 + self._step * self._period_ns + offset

    def record_step(
        self,
        state: Sequence[float] | NDArray[np.floating[Any]],
        action: str,
        *,
        true_pose: Sequence[float] | None = None,
        image: NDArray[np.uint8] | None = None,
        docked_after: bool = False,
    ) -> None:
        """Log one step: (image), perceived state, (true pose), action, docked flag."""
        values = np.asarray(state, dtype=np.float64).reshape(-1)
        if values.size != len(self.state_names):
            msg = (
                f"{self.path}: state: expected {len(self.state_names)} values "
                f"({', '.join(self.state_names)}), got {values.size}"
            )
            raise EvaluationError(msg)
        if image is not None:
            self._write_image(image, self._t(_OFF_IMAGE))
        t_state = self._t(_OFF_STATE)
        state_msg: dict[str, Any] = {
            "header": {"stamp": _stamp(t_state), "frame_id": self._frame_id}
        }
        state_msg.update({n: float(v) for n, v in zip(self.state_names, values, strict=True)})
        self._writer.write_message(
            self.topics.state, self._state_schema, state_msg, log_time=t_state, sequence=self._step
        )
        if true_pose is not None:
            x, y, theta = (float(v) for v in true_pose)
            self._writer.write_message(
                self.topics.pose,
                self._pose_schema,
                {"x": x, "y": y, "theta": theta},
                log_time=t_state,
                sequence=self._step,
            )
        t_action = self._t(_OFF_ACTION)
        self._writer.write_message(
            self.topics.action,
            self._action_schema,
            {"data": str(action)},
            log_time=t_action,
            sequence=self._step,
        )
        t_done = self._t(self._period_ns - 1_000_000)
        self._writer.write_message(
            self.topics.docked,
            self._bool_schema,
            {"data": bool(docked_after)},
            log_time=t_done,
            sequence=self._step,
        )
        self._step += 1

    def _write_image(self, image: NDArray[np.uint8], t_ns: int) -> None:
        arr = np.asarray(image)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
            msg = f"{self.path}: image: expected uint8 (H, W, 3), got {arr.dtype} {arr.shape}"
            raise EvaluationError(msg)
        if self._image_schema is None:
            self._image_schema = self._writer.register_msgdef("sensor_msgs/msg/Image", IMAGE_MSGDEF)
        h, w, _ = arr.shape
        self._writer.write_message(
            self.topics.image,
            self._image_schema,
            {
                "header": {"stamp": _stamp(t_ns), "frame_id": self._frame_id},
                "height": h,
                "width": w,
                "encoding": "rgb8",
                "is_bigendian": 0,
                "step": 3 * w,
                "data": np.ascontiguousarray(arr).tobytes(),
            },
            log_time=t_ns,
            sequence=self._step,
        )

    def add_metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """Write an MCAP metadata record; non-string values are JSON-encoded."""
        self._writer.add_metadata(
            name, {k: v if isinstance(v, str) else json.dumps(v) for k, v in data.items()}
        )

    def close(self) -> None:
        """Finish the MCAP summary and close the file (idempotent)."""
        if not self._closed:
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._fh.close()

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
        if exc_type is not None:
            self.path.unlink(missing_ok=True)
