"""Gymnasium environments of the two docking tasks: ``DockForwardEnv``, ``DockBackwardEnv``.

One step is one of the paper's discrete actions ``["F","B","L","R","TL","TR"]``
executed with actuation noise; the observation is the *perceived* state
(float32): forward ``(d, phi, alpha)``, backward ``(size_left, size_right,
head_pan)`` with NaN for an undetected marker (see :class:`DockBackwardEnv`).

An episode ends when

* the perceived state passes the goal test (the discretizer's goal cell):
  outcome ``"success"`` (reward 1) when the true pose is within the goal
  tolerance, else ``"false_positive"``;
* the robot collides with the station or leaves the workspace (the paper's
  abort criteria), or -- only when ``max_lost_steps`` is given -- has not
  seen the markers for that many steps: ``"aborted"`` (terminated);
* the step budget ``max_steps`` runs out: ``"aborted"`` (truncated).

``info`` always has ``true_pose`` (x, y, yaw), ``perceived_goal``,
``step``, ``visible`` (detected marker ids), ``head_pan`` (true pan of the
camera, rad) and ``actuation`` (what the last move did: ``nominal`` |
``stand`` | ``turn`` | ``opposite`` | ``partial``); at the end also ``outcome`` and
``abort_reason`` (``collision`` | ``workspace`` | ``landmark_lost`` |
``max_steps``, or None). With ``record_images=True`` it has ``image`` (the
camera frame, uint8 H×W×3).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.analytic import EXACT_MODEL, AnalyticModel, AnalyticPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.perception import (
    BACKWARD_NAMES,
    FORWARD_NAMES,
    GoalTest,
    Perception,
    PerceptionNoise,
    apply_noise,
    backward_goal,
    backward_state,
    forward_goal,
    forward_state,
    read_pan,
    recentre_head,
    to_nan,
)
from dockrl.evaluation.envs.docking.robot import (
    ACTIONS,
    ActuationNoise,
    Pose,
    action_index,
    body_move,
    noisy_displacement,
    wrap_angle,
)
from dockrl.evaluation.envs.docking.scenario import (
    BACKWARD,
    DEFAULT_GEOMETRY,
    FORWARD,
    Marker,
    Scenario,
    StationGeometry,
)
from dockrl.io.table import check_keys

ObsArray = NDArray[np.float32]


def _make_analytic(
    camera: CameraModel, model: AnalyticModel | None, markers: tuple[Marker, ...]
) -> Perception:
    return AnalyticPerception(camera, model, markers)


def _make_rendered(
    camera: CameraModel, model: AnalyticModel | None, markers: tuple[Marker, ...]
) -> Perception:
    from dockrl.evaluation.envs.docking.aruco import RenderedPerception

    perception: Perception = RenderedPerception(camera, markers=markers)
    return perception


PerceptionFactory = Callable[[CameraModel, AnalyticModel | None, tuple[Marker, ...]], Perception]
#: perception mode -> factory(camera, analytic model, the station's markers)
PERCEPTION_MODES: dict[str, PerceptionFactory] = {
    "analytic": _make_analytic,
    "rendered": _make_rendered,
}


def _coerce_noise(value: Any, cls: type[Any], field: str) -> Any:
    if value is None or value is True:
        return cls()
    if isinstance(value, cls):
        return value
    if value is False:
        return cls(**dict.fromkeys(cls.__dataclass_fields__, 0.0))
    if isinstance(value, Mapping):
        check_keys(value, cls.__dataclass_fields__, field, "", EvaluationError)
        return cls(**{k: float(v) for k, v in value.items()})
    msg = f"{field}: expected {cls.__name__}, a dict, a bool or None, got {type(value).__name__}"
    raise EvaluationError(msg)


def parse_pose(value: Any, field: str = "options.pose") -> Pose:
    """A start pose ``(x, y, yaw)`` from user input; raises :class:`EvaluationError`.

    >>> parse_pose([0.4, 0.0, 3.0])
    (0.4, 0.0, 3.0)
    """
    try:
        vals = [float(v) for v in value]
    except (TypeError, ValueError) as err:
        msg = f"{field}: expected (x, y, yaw) numbers, got {value!r}"
        raise EvaluationError(msg) from err
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        msg = f"{field}: expected 3 finite numbers (x, y, yaw), got {value!r}"
        raise EvaluationError(msg)
    return (vals[0], vals[1], wrap_angle(vals[2]))


class DockEnv(gym.Env[ObsArray, np.int64]):
    """Common machinery of the docking envs (see the module docstring).

    ``noise`` / ``perception_noise``: None or True = the defaults, False = none,
    a dict overrides fields. ``perception_noise=False`` (without an explicit
    ``analytic_model``) also makes the analytic perception exact (pure
    geometry: no fitted renderer size bias); the rendered mode keeps its own
    pixel aliasing.

    ``marker_size``, ``marker_spacing``, ``marker_offset_y`` (m): the station's
    open marker geometry (:class:`~dockrl.evaluation.envs.docking.scenario.StationGeometry`,
    validated there: an invalid value is an :class:`EvaluationError` naming it).
    Every consumer takes the resulting markers: the rendered world and its
    ArUco view limit, the analytic model, the perceived states (marker sizes),
    the scenario (``self.scenario.markers``: the start poses about the
    markers' centre, the expert tele-operator's view). The goal pose, the
    contacts, the tolerances and the goal test (the preset's goal cell) do not
    move. The defaults are the simulator's station.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012
    scenario: Scenario
    state_names: ClassVar[tuple[str, ...]]
    action_names: ClassVar[tuple[str, ...]] = ACTIONS

    def __init__(
        self,
        *,
        perception: str = "analytic",
        render_size: tuple[int, int] = (320, 240),
        noise: ActuationNoise | Mapping[str, float] | bool | None = None,
        perception_noise: PerceptionNoise | Mapping[str, float] | bool | None = None,
        analytic_model: AnalyticModel | None = None,
        max_steps: int = 200,
        max_lost_steps: int | None = None,
        goal_test: GoalTest | None = None,
        render_mode: str | None = None,
        record_images: bool = False,
        marker_size: float = DEFAULT_GEOMETRY.marker_size,
        marker_spacing: float = DEFAULT_GEOMETRY.marker_spacing,
        marker_offset_y: float = DEFAULT_GEOMETRY.marker_offset_y,
    ) -> None:
        if perception not in PERCEPTION_MODES:
            msg = f"perception: unknown mode {perception!r} (known: {sorted(PERCEPTION_MODES)})"
            raise EvaluationError(msg)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            msg = f"render_mode: unsupported {render_mode!r} (supported: rgb_array or None)"
            raise EvaluationError(msg)
        checks: list[tuple[str, Any, int]] = [("max_steps", max_steps, 1)]
        if max_lost_steps is not None:
            checks.append(("max_lost_steps", max_lost_steps, 1))
        for name, value, low in checks:
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                msg = f"{name}: must be an integer >= {low}, got {value!r}"
                raise EvaluationError(msg)
        try:
            width, height = (int(v) for v in render_size)
        except (TypeError, ValueError) as err:
            msg = f"render_size: expected (width, height), got {render_size!r}"
            raise EvaluationError(msg) from err
        self.geometry = StationGeometry(marker_size, marker_spacing, marker_offset_y)
        if not self.geometry.is_default:
            self.scenario = type(self).scenario.with_geometry(self.geometry)
        markers = self.scenario.markers
        self.camera = CameraModel(width=width, height=height)
        self.perception_mode = perception
        self.actuation_noise: ActuationNoise = _coerce_noise(noise, ActuationNoise, "noise")
        self.perception_noise: PerceptionNoise = _coerce_noise(
            perception_noise, PerceptionNoise, "perception_noise"
        )
        self.max_steps = max_steps
        self.max_lost_steps = max_lost_steps
        self.goal_test: GoalTest = goal_test or self.default_goal_test()
        self.render_mode = render_mode
        self.record_images = record_images
        # perception_noise=False without an explicit analytic model: exact analytic
        # perception (pure geometry: no size bias, deterministic marginal detections)
        self._exact = perception_noise is False and analytic_model is None
        if self._exact:
            analytic_model = EXACT_MODEL
        self._perception = PERCEPTION_MODES[perception](self.camera, analytic_model, markers)
        self._analytic = AnalyticPerception(self.camera, analytic_model, markers)
        self._world: Any = None
        self.action_space = gym.spaces.Discrete(len(ACTIONS))
        self.box: gym.spaces.Box = self._obs_space()
        self.observation_space = self.box  # type: ignore[assignment]
        self.pose: Pose = self.scenario.goal_pose
        self.head_pan = 0.0
        self.steps = 0
        self._lost = 0
        self._act_rng = np.random.default_rng()
        self._perc_rng = np.random.default_rng()
        self._last_obs = np.zeros(3, dtype=np.float32)
        self._image: NDArray[np.uint8] | None = None

    # --- per-task hooks --------------------------------------------------
    def default_goal_test(self) -> GoalTest:  # pragma: no cover - overridden
        raise NotImplementedError

    def _obs_space(self) -> gym.spaces.Box:  # pragma: no cover - overridden
        raise NotImplementedError

    def _state(
        self, det: dict[int, NDArray[np.float64]], measured_pan: float
    ) -> tuple[NDArray[Any], bool]:
        """``(state, markers seen)``; an undetected variable is NaN (its absent value)."""
        raise NotImplementedError  # pragma: no cover - overridden

    # --- gymnasium API -----------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsArray, dict[str, Any]]:
        """Start an episode at ``options["pose"]`` or at a random start pose."""
        super().reset(seed=seed)
        # separate streams: the same seed and actions give the same true poses
        # whatever the perception mode consumes
        act_seed, perc_seed = (int(v) for v in self.np_random.integers(0, 2**63 - 1, size=2))
        self._act_rng = np.random.default_rng(act_seed)
        self._perc_rng = np.random.default_rng(perc_seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"pose"})
        if unknown:
            msg = f"options: {unknown[0]}: unknown reset option (known: ['pose'])"
            raise EvaluationError(msg)
        if "pose" in options:
            self.pose = parse_pose(options["pose"])
        else:
            self.pose = self._sample_start()
        self.steps = 0
        self._lost = 0
        self.head_pan = self.scenario.start_pan
        obs, visible = self._perceive()
        info = self._info(visible, "nominal")
        return obs, info

    def step(self, action: Any) -> tuple[ObsArray, float, bool, bool, dict[str, Any]]:
        """Execute one action; see the module docstring for the outcomes."""
        a = action_index(action)
        (fwd, left, turn), mode = noisy_displacement(
            ACTIONS[a], self.actuation_noise, self._act_rng
        )
        self.pose = body_move(self.pose, fwd, left, turn)
        self.steps += 1
        obs, visible = self._perceive()
        info = self._info(visible, mode)
        outcome: str | None = None
        reason: str | None = None
        if self.scenario.collides(self.pose):
            outcome, reason = "aborted", "collision"
        elif not self.scenario.in_workspace(self.pose):
            outcome, reason = "aborted", "workspace"
        elif self.max_lost_steps is not None and self._lost >= self.max_lost_steps:
            outcome, reason = "aborted", "landmark_lost"
        elif info["perceived_goal"]:
            outcome = "success" if self.scenario.at_goal(self.pose) else "false_positive"
        truncated = outcome is None and self.steps >= self.max_steps
        if truncated:
            outcome, reason = "aborted", "max_steps"
        if outcome is not None:
            info["outcome"] = outcome
            info["abort_reason"] = reason
        reward = 1.0 if outcome == "success" else 0.0
        terminated = outcome is not None and not truncated
        return obs, reward, terminated, truncated, info

    def render(self) -> NDArray[np.uint8] | None:
        """The current camera frame (rgb_array mode), rendered with pybullet."""
        if self.render_mode != "rgb_array":
            return None
        if self._image is None:
            self._image = self._render_image()
        return self._image

    def close(self) -> None:
        """Release the pybullet client(s) (idempotent)."""
        if self._world is not None:
            self._world.close()
            self._world = None
        close = getattr(self._perception, "close", None)
        if close is not None:
            close()

    # --- internals ---------------------------------------------------------
    def _sample_start(self) -> Pose:
        rng = self.np_random
        for _ in range(200):
            pose = self.scenario.sample_start(rng)
            if self.scenario.collides(pose) or not self.scenario.in_workspace(pose):
                continue
            seen = self._analytic.visible(pose, self.scenario.start_pan)
            if 1 in seen and 2 in seen:
                return pose
        msg = f"{self.scenario.name}: start: no visible start pose in 200 samples"
        raise EvaluationError(msg)  # pragma: no cover

    def _clip(self, state: NDArray[Any]) -> ObsArray:
        space = self.box
        return np.clip(np.asarray(state, dtype=np.float32), space.low, space.high)

    def _perceive(self) -> tuple[ObsArray, list[int]]:
        rng = self._perc_rng
        detect_rng = None if self._exact else rng
        measured = 0.0
        if self.scenario.head_tracking:
            # the tracker's frame at the current head angle: it re-centres on what
            # it detects, or holds the head when it sees no small marker
            frame = self._perception.detect(self.pose, self.head_pan, detect_rng)
            frame = apply_noise(frame, self.perception_noise, self.camera, rng)
            self.head_pan = recentre_head(
                self.head_pan, frame, self.camera, self.perception_noise, rng
            )
            measured = read_pan(self.head_pan, self.perception_noise, rng)
        self._image = None
        det = self._perception.detect(self.pose, self.head_pan, detect_rng)
        if self.perception_mode == "rendered":
            self._image = getattr(self._perception, "last_image", None)
        if self._image is None and self.record_images:
            self._image = self._render_image()
        det = apply_noise(det, self.perception_noise, self.camera, rng)
        state, seen = self._state(det, measured)
        self._lost = 0 if seen else self._lost + 1
        self._last_obs = self._clip(state)
        return self._last_obs.copy(), sorted(det)

    def _render_image(self) -> NDArray[np.uint8]:
        world = getattr(self._perception, "world", None)
        if world is None:
            if self._world is None:
                from dockrl.evaluation.envs.docking.world import DockWorld

                self._world = DockWorld(self.camera, markers=self.scenario.markers)
            world = self._world
        image: NDArray[np.uint8] = world.render(self.pose, self.head_pan)
        return image

    def _info(self, visible: list[int], mode: str) -> dict[str, Any]:
        info: dict[str, Any] = {
            "true_pose": tuple(float(v) for v in self.pose),
            "perceived_goal": bool(self.goal_test(self._last_obs)),
            "step": self.steps,
            "visible": visible,
            "head_pan": float(self.head_pan),
            "actuation": mode,
        }
        if self.record_images and self._image is not None:
            info["image"] = self._image
        return info


class DockForwardEnv(DockEnv):
    """Forward docking for grasping: observation ``(d, phi, alpha)``, head fixed.

    When either small marker is not detected none of the three can be
    computed: the observation is ``(NaN, NaN, NaN)``, the "marker not
    detected" state (the ``dock-forward`` preset's absent values; the space
    is a :class:`MaybeAbsentBox`), and the goal test fails on it.
    """

    scenario = FORWARD
    state_names = FORWARD_NAMES

    def default_goal_test(self) -> GoalTest:
        return forward_goal

    def _obs_space(self) -> gym.spaces.Box:
        low = np.array([0.0, -100.0, -math.pi / 2], dtype=np.float32)
        high = np.array([1000.0, 100.0, math.pi / 2], dtype=np.float32)
        return MaybeAbsentBox(low, high, absent=(0, 1, 2))

    def _state(
        self, det: dict[int, NDArray[np.float64]], measured_pan: float
    ) -> tuple[NDArray[Any], bool]:
        state = forward_state(det, self.camera, self.scenario.markers)
        if state is None:
            return np.full(3, math.nan), False
        return state, True


class MaybeAbsentBox(gym.spaces.Box):
    """A Box whose ``absent`` components may also be NaN (an undetected landmark).

    >>> box = MaybeAbsentBox(np.zeros(2, np.float32), np.ones(2, np.float32), absent=(0,))
    >>> box.contains(np.array([np.nan, 0.5], np.float32))
    True
    >>> box.contains(np.array([0.5, np.nan], np.float32))
    False
    """

    def __init__(
        self, low: NDArray[np.float32], high: NDArray[np.float32], absent: tuple[int, ...]
    ) -> None:
        super().__init__(low=low, high=high, dtype=np.float32)
        self.absent = tuple(absent)

    def contains(self, x: Any) -> bool:
        """Box membership with NaN allowed in the ``absent`` components."""
        if not isinstance(x, np.ndarray) or x.shape != self.shape:
            return bool(super().contains(x))
        filled = np.array(x, dtype=self.dtype, copy=True)
        idx = list(self.absent)
        filled[idx] = np.where(np.isnan(filled[idx]), self.low[idx], filled[idx])
        return bool(super().contains(filled))


class DockBackwardEnv(DockEnv):
    """Backward docking for recharging: ``(size_left, size_right, head_pan)``.

    The head tracks the markers it detects and holds when it detects none
    (:func:`~dockrl.evaluation.envs.docking.perception.recentre_head`: no ground
    truth reaches the observation); an undetected marker reads NaN (the dataset
    convention; the observation space is a :class:`MaybeAbsentBox`), or
    ``absent_value`` when given (e.g.
    :data:`~dockrl.evaluation.envs.docking.perception.ABSENT_SENTINEL` = -1.0 for
    consumers that cannot take NaN; then the space is a plain Box). With
    ``max_lost_steps``, both markers missing for that many steps aborts.
    """

    scenario = BACKWARD
    state_names = BACKWARD_NAMES

    def __init__(self, *, absent_value: float = math.nan, **kwargs: Any) -> None:
        try:
            value = float(absent_value)
        except (TypeError, ValueError) as err:
            msg = f"absent_value: expected a number or NaN, got {absent_value!r}"
            raise EvaluationError(msg) from err
        if math.isinf(value) or value > 0:
            msg = f"absent_value: must be NaN or a number <= 0, got {absent_value!r}"
            raise EvaluationError(msg)
        self.absent_value = value
        super().__init__(**kwargs)

    def default_goal_test(self) -> GoalTest:
        return backward_goal

    def to_state(self, obs: NDArray[Any]) -> NDArray[np.float64]:
        """The state as a dataset holds it: NaN where a marker is absent (rollouts
        call this): ``absent_value``, or the -1 sentinel when that is NaN, becomes NaN."""
        if math.isnan(self.absent_value):
            return to_nan(obs)
        return to_nan(obs, self.absent_value)

    def _obs_space(self) -> gym.spaces.Box:
        high = np.array([1000.0, 1000.0, math.pi], dtype=np.float32)
        if math.isnan(self.absent_value):
            low = np.array([0.0, 0.0, -math.pi], dtype=np.float32)
            return MaybeAbsentBox(low, high, absent=(0, 1))
        low = np.array([self.absent_value, self.absent_value, -math.pi], dtype=np.float32)
        return gym.spaces.Box(low=low, high=high, dtype=np.float32)

    def _state(
        self, det: dict[int, NDArray[np.float64]], measured_pan: float
    ) -> tuple[NDArray[Any], bool]:
        state = backward_state(det, self.camera, measured_pan, self.scenario.markers)
        seen = bool(np.isfinite(state[:2]).any())
        if not math.isnan(self.absent_value):
            state[:2] = np.where(np.isnan(state[:2]), self.absent_value, state[:2])
        return state, seen
