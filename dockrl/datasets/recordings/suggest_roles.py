"""Which topic is the state, which the action, which the clock: tele-operation conventions.

The rules :func:`~dockrl.datasets.recordings.suggest.suggest_map` applies, each
guess with its reason (the skeleton prints it after ``GUESS``):

- **Action = a command.** A topic's name words and type score it
  (:func:`command_score`): ``leader``, ``cmd`` / ``*_cmd`` / ``cmd_vel``,
  ``command(s)`` / ``joint_commands``, ``teleop``, ``joy``, ``action``,
  ``desired`` / ``target`` / ``setpoint`` and the command types (``Twist``,
  ``Joy``, ``JointTrajectory``, ``String`` labels, ...) count for it;
  ``follower``, ``actual`` / ``measured`` / ``feedback``, ``state(s)``,
  ``odom`` and the observation types (``JointState``, ``Odometry``, poses,
  ``Imu``) against it. The best positive score is the action; there is no
  fallback to "some other numeric topic" (that made fingertip pressure an
  action).
- **State = an observation**, never the action's topic unless nothing else
  is numeric (then said so); among observations the conventional types and
  names first, then the most messages.
- **Fields: actual over desired.** For the state, paths under ``desired`` /
  ``target`` / ``command`` / ``error`` are dropped when others exist and
  ``actual`` / ``measured`` / ``feedback`` ones go first; for an action the
  other way round.
- **No command topic:** the action is the state topic's velocities
  (``velocity`` arrays, ``twist`` fields) when it has them, with a GUESS
  saying it is the state's own topic; ``action_topic`` (``--action-topic``)
  is how a user asks for one explicitly.
- **Clock = a busy topic:** the mapped topic with the highest rate among
  those with at least :data:`MIN_CLOCK_MESSAGES` messages (a 1-message
  ``CameraInfo`` never clocks), except a label (``String``) action, whose
  messages are the frames.
- **Leader / follower pairs:** several ``leader`` topics of one type become
  ``[[action.sources]]`` and their ``follower`` twins ``[[state.sources]]``,
  each named with a ``prefix`` from the words that tell them apart
  (``left_``), so two arms' identical joint names stay apart.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from dockrl.datasets.recordings.inspect import TopicSummary


@dataclass
class Candidate:
    """One decodable topic with its numeric fields."""

    topic: TopicSummary
    scalars: list[str] = field(default_factory=list)
    arrays: dict[str, int] = field(default_factory=dict)
    names: dict[str, list[str]] = field(default_factory=dict)
    labels: list[str] = field(default_factory=list)

    @property
    def short_type(self) -> str:
        """``Twist`` of ``geometry_msgs/msg/Twist`` (or of ``foxglove.Twist``)."""
        return self.topic.type.replace(".", "/").rsplit("/", 1)[-1]


#: Name words of commands (score for the action role).
COMMAND_WORDS = {
    "leader": 4,
    "cmd": 3,
    "command": 3,
    "commands": 3,
    "teleop": 2,
    "joy": 2,
    "action": 2,
    "actions": 2,
    "desired": 2,
    "target": 2,
    "setpoint": 2,
    "goal": 1,
    "reference": 1,
}
#: Name words of observations (score against the action role).
OBSERVATION_WORDS = {
    "follower": 4,
    "actual": 3,
    "measured": 3,
    "feedback": 3,
    "observation": 2,
    "state": 1,
    "states": 1,
    "odom": 1,
    "odometry": 1,
    "sensor": 1,
    "sensors": 1,
}
COMMAND_TYPES = {
    "Twist",
    "TwistStamped",
    "Joy",
    "String",
    "Int32",
    "Int64",
    "JointTrajectory",
    "JointJog",
    "MultiDOFJointTrajectory",
    "AckermannDriveStamped",
}
OBSERVATION_TYPES = {
    "JointState",
    "Odometry",
    "Pose",
    "PoseStamped",
    "PoseWithCovarianceStamped",
    "Pose2D",
    "PoseInFrame",
    "TransformStamped",
    "TFMessage",
    "Imu",
    "Vector3Stamped",
    "Point",
    "PointStamped",
    "JointTrajectoryControllerState",
    "NavSatFix",
}
#: Types mapped as the state only when nothing else is numeric, never as the action
#: (calibration, diagnostics, logs).
SKIP_TYPES = {"CameraInfo", "CameraCalibration", "Log", "DiagnosticArray", "ParameterEvent"}
#: A clock topic needs at least this many messages (when any mapped topic has them).
MIN_CLOCK_MESSAGES = 10
#: Path words of set-points and of measurements (fields: actual over desired).
DESIRED_PARTS = {"desired", "target", "command", "commanded", "setpoint", "reference", "goal"}
ACTUAL_PARTS = {"actual", "measured", "feedback", "current"}


def words(topic: str) -> list[str]:
    """The lower-case words of a topic name.

    >>> words("/left_leader/joint_states"), words("/turtle1/cmd_vel")
    (['left', 'leader', 'joint', 'states'], ['turtle1', 'cmd', 'vel'])
    """
    return [w for w in re.split(r"[^a-z0-9]+", topic.lower()) if w]


def command_score(c: Candidate) -> tuple[int, list[str]]:
    """How much ``c`` looks like a command (> 0) or an observation (< 0), and why."""
    score, why = 0, []
    for w in dict.fromkeys(words(c.topic.topic)):
        if w in COMMAND_WORDS:
            score += COMMAND_WORDS[w]
            why.append(f'"{w}" in the name')
        elif w in OBSERVATION_WORDS:
            score -= OBSERVATION_WORDS[w]
            why.append(f'"{w}" in the name')
    if c.short_type in COMMAND_TYPES:
        score += 2
        why.append(f"a {c.short_type}")
    elif c.short_type in OBSERVATION_TYPES:
        score -= 1
        why.append(f"a {c.short_type}")
    return score, why


def usable(c: Candidate) -> bool:
    """True when ``c`` can be a vector (it has numeric fields)."""
    return bool(c.scalars or c.arrays)


def demoted(c: Candidate) -> bool:
    """True for a :data:`SKIP_TYPES` topic (a state of last resort, never an action)."""
    return c.short_type in SKIP_TYPES


def prefer_paths(paths: Sequence[str], *, action: bool) -> list[str]:
    """``paths`` without the other role's paths (when some remain), own role's first.

    >>> prefer_paths(["desired.positions", "actual.positions", "error.positions"], action=False)
    ['actual.positions']
    >>> prefer_paths(["desired.positions", "actual.positions"], action=True)
    ['desired.positions']
    """
    own = DESIRED_PARTS if action else ACTUAL_PARTS
    other = (ACTUAL_PARTS if action else DESIRED_PARTS) | {"error"}
    keep = [p for p in paths if not set(p.split(".")) & other] or list(paths)
    return sorted(keep, key=lambda p: not set(p.split(".")) & own)


def velocities(c: Candidate) -> Candidate | None:
    """``c`` reduced to its velocity fields (``velocity`` arrays, ``twist`` scalars)."""
    arrays = {k: n for k, n in c.arrays.items() if k.rsplit(".", 1)[-1].startswith("velocit")}
    scalars = [f for f in c.scalars if "twist" in f.split(".") or "velocity" in f.lower()]
    if not arrays and not scalars:
        return None
    return replace(c, scalars=scalars, arrays=arrays)


@dataclass
class Choice:
    """The guessed roles: action and state parts (several for arm pairs), the clock."""

    actions: list[Candidate]
    states: list[Candidate]
    clock: Candidate
    action_why: str
    state_why: str
    clock_why: str
    prefixes: dict[str, str]
    action_from_state: bool = False


def _rank_states(cands: list[Candidate]) -> list[Candidate]:
    def key(c: Candidate) -> tuple[bool, bool, int, int]:
        few = c.topic.count < MIN_CLOCK_MESSAGES
        return (demoted(c), few, command_score(c)[0], -c.topic.count)

    return sorted(cands, key=key)


def _pairs(best: Candidate, pool: list[Candidate], word: str) -> list[Candidate]:
    """The candidates of ``best``'s type whose names hold ``word`` (an arm group)."""
    if word not in words(best.topic.topic):
        return [best]
    group = [c for c in pool if c.short_type == best.short_type and word in words(c.topic.topic)]
    return sorted(group, key=lambda c: c.topic.topic) if len(group) > 1 else [best]


def _prefixes(group: list[Candidate]) -> dict[str, str]:
    """Topic -> ``prefix`` from the words only it has in its group (``left_``)."""
    if len(group) < 2:
        return {}
    sets = [words(c.topic.topic) for c in group]
    out = {}
    for c, ws in zip(group, sets, strict=True):
        own = [w for w in ws if sum(w in other for other in sets) == 1]
        out[c.topic.topic] = ("_".join(own) or c.topic.topic.strip("/").replace("/", "_")) + "_"
    return out


def _clock(parts: list[Candidate], discrete: bool) -> tuple[Candidate, str]:
    if discrete:
        return parts[0], "one frame per label message (a label action is an event)"
    busy = [c for c in parts if c.topic.count >= MIN_CLOCK_MESSAGES and not demoted(c)] or parts
    best = max(busy, key=lambda c: (c.topic.rate_hz or 0.0, c.topic.count))
    rate = best.topic.rate_hz
    hz = f"{rate:.1f} Hz" if rate else "no rate"
    return best, f"the busiest mapped topic ({best.topic.count} msgs, {hz})"


def _stand_in(state: Candidate, rest: list[Candidate]) -> tuple[list[Candidate], str]:
    """The action of a recording without a command topic: another numeric topic that is
    not an observation by name or type, else the state topic's velocities, else the
    next topic; the reason says which."""
    least = min(MIN_CLOCK_MESSAGES, state.topic.count)  # never a handful next to many
    fit = [c for c in rest if not demoted(c) and c.topic.count >= least]
    loose = sorted((c for c in fit if command_score(c)[0] >= 0), key=lambda c: -c.topic.count)
    head = "no command topic found: "
    tail = " (name yours, or --action-topic)"
    if loose:
        return [loose[0]], head + "the busiest other numeric topic" + tail
    moving = velocities(state)
    if moving is not None:
        return [moving], head + "the state topic's own velocities (same topic)" + tail
    if fit:
        return [fit[0]], head + "the next observation" + tail
    return [state], head + "the state topic's own values (same topic, same fields)" + tail


def choose(
    cands: list[Candidate],
    *,
    state_topic: str | None = None,
    action_topic: str | None = None,
) -> Choice | None:
    """The roles for ``cands`` (None when no topic has numeric fields for the state)."""
    numeric = [c for c in cands if usable(c)]
    labelled = [c for c in cands if c.labels and c.short_type == "String"]
    asked = {c.topic.topic: c for c in cands}
    scored = {c.topic.topic: command_score(c) for c in numeric + labelled}
    commands = sorted(
        (c for c in numeric + labelled if scored[c.topic.topic][0] > 0 and not demoted(c)),
        key=lambda c: (-scored[c.topic.topic][0], c.labels != [], -c.topic.count),
    )
    if action_topic is not None and action_topic in asked:
        commands = [asked[action_topic]]
    pool = [c for c in numeric if not commands or c.topic.topic != commands[0].topic.topic]
    if state_topic is not None and state_topic in asked:
        pool = [asked[state_topic]]
    observations = _rank_states(pool)
    if not commands and not observations:
        return None
    state_why = "an observation"
    if not observations:  # only a command topic: it is the state too (if it is numeric)
        if not usable(commands[0]):
            return None
        observations = [commands[0]]
        state_why = "no other numeric topic: the action's own topic"
    best_state = observations[0]
    if commands:
        action, (_, why) = commands[0], scored.get(commands[0].topic.topic, (0, ["asked"]))
        actions = _pairs(action, commands, "leader")
        action_why = "a command: " + ", ".join(why or ["asked (--action-topic)"])
        from_state = action.topic.topic == best_state.topic.topic
    else:
        actions, action_why = _stand_in(best_state, observations[1:])
        from_state = actions[0].topic.topic == best_state.topic.topic
    states = _pairs(best_state, observations, "follower")
    if state_topic is None:
        state_why += ": " + ", ".join(command_score(best_state)[1] or ["numeric fields"])
    else:
        state_why = "asked (--state-topic)"
    discrete = actions[0].short_type == "String" and bool(actions[0].labels)
    clock, clock_why = _clock([*actions, *states], discrete)
    prefixes = {**_prefixes(actions), **_prefixes(states)}
    return Choice(actions, states, clock, action_why, state_why, clock_why, prefixes, from_state)
