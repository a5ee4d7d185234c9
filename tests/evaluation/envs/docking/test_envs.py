"""Tests of dockrl.evaluation.envs.docking.envs: the gymnasium docking environments."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.analytic import EXACT_MODEL, AnalyticModel
from dockrl.evaluation.envs.docking.envs import DockBackwardEnv, DockEnv, DockForwardEnv, parse_pose
from dockrl.evaluation.envs.docking.perception import ABSENT_SENTINEL, to_nan
from dockrl.evaluation.envs.docking.robot import ACTIONS
from dockrl.evaluation.envs.docking.scenario import BACKWARD, FORWARD, MARKER_HALF_SPACING

EXACT = {"noise": False, "perception_noise": False, "analytic_model": EXACT_MODEL}


@pytest.mark.parametrize("cls", [DockForwardEnv, DockBackwardEnv])
def test_check_env_analytic(cls: type[DockEnv]) -> None:
    check_env(cls(), skip_render_check=True)


@pytest.mark.parametrize("cls", [DockForwardEnv, DockBackwardEnv])
def test_random_starts_are_about_40cm_away_and_see_the_markers(cls: type[DockEnv]) -> None:
    env = cls(perception_noise={"miss_prob": 0.0})
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        x, y, _ = info["true_pose"]
        assert 0.35 <= math.hypot(x, y) <= 0.44
        assert {1, 2} <= set(info["visible"])
        assert env.observation_space.contains(obs)
        assert not info["perceived_goal"]


def test_reset_is_reproducible_by_seed() -> None:
    env = DockForwardEnv()
    a = [env.reset(seed=3)[0]] + [env.step(i % 6)[0] for i in range(5)]
    b = [env.reset(seed=3)[0]] + [env.step(i % 6)[0] for i in range(5)]
    np.testing.assert_array_equal(np.array(a), np.array(b))


def test_forward_state_at_the_goal_pose() -> None:
    env = DockForwardEnv(**EXACT)
    obs, info = env.reset(options={"pose": FORWARD.goal_pose})
    assert obs == pytest.approx([15.0, 0.0, 0.0], abs=1e-3)
    assert info["perceived_goal"]
    assert FORWARD.pose_error(info["true_pose"]) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_forward_state_signs() -> None:
    env = DockForwardEnv(**EXACT)
    # standing to the robot's right of the markers (y > 0 when facing -x): markers on the left
    obs, _ = env.reset(options={"pose": (0.30, 0.05, math.pi)})
    assert obs[2] > 0.1 and obs[1] == pytest.approx(0.0, abs=1e-3)
    # yawed left (counter-clockwise): the panel's left side recedes along the axis -> phi > 0
    obs, _ = env.reset(options={"pose": (0.30, 0.0, math.pi + 0.2)})
    spacing_cm = 200.0 * MARKER_HALF_SPACING
    assert obs[1] == pytest.approx(spacing_cm * math.sin(0.2), abs=0.05)
    assert obs[0] == pytest.approx(30.0 * math.cos(0.2), abs=0.3)


@pytest.mark.slow
def test_forward_tolerance_covers_the_goal_cell() -> None:
    """Every exact pose whose noise-free state is in the goal cell is docked (no false
    positive without noise), and the tolerance is not much wider than that region."""
    env = DockForwardEnv(**EXACT)
    rng = np.random.default_rng(1)
    inside = []
    for _ in range(3000):
        pose = (
            rng.uniform(0.1001, 0.19),  # from the collision line (d < 15 clips into bin 0)
            rng.uniform(-0.05, 0.05),
            math.pi + rng.uniform(-0.2, 0.2),
        )
        _, info = env.reset(options={"pose": pose})
        if info["perceived_goal"]:
            inside.append(FORWARD.pose_error(pose))
            assert FORWARD.at_goal(pose), pose
    signed = np.array(inside)
    err = np.abs(signed)
    assert len(inside) > 50
    # the cell reaches the tolerance's edges (within 20 %), down to the collision line
    assert signed[:, 0].max() > 0.8 * FORWARD.tol_xy[0]
    assert FORWARD.tol_dx_min is not None
    assert signed[:, 0].min() < 0.95 * FORWARD.tol_dx_min
    assert err[:, 1].max() > 0.8 * FORWARD.tol_xy[1]
    assert err[:, 2].max() > 0.8 * FORWARD.tol_yaw


def test_forward_step_f_reaches_goal_with_reward() -> None:
    env = DockForwardEnv(**EXACT)
    env.reset(options={"pose": (0.175, 0.0, math.pi)})
    _, reward, terminated, truncated, info = env.step(ACTIONS.index("F"))
    assert info["true_pose"][0] == pytest.approx(0.15)
    assert (reward, terminated, truncated, info["outcome"], info["abort_reason"]) == (
        1.0,
        True,
        False,
        "success",
        None,
    )


def test_false_positive_when_perceived_goal_but_pose_off() -> None:
    # a goal test that always fires turns any non-goal pose into a false positive
    env = DockForwardEnv(**EXACT, goal_test=lambda s: True)
    env.reset(options={"pose": (0.30, 0.0, math.pi)})
    _, reward, terminated, _, info = env.step(0)
    assert (reward, terminated, info["outcome"]) == (0.0, True, "false_positive")


def test_collision_aborts() -> None:
    env = DockForwardEnv(**EXACT, goal_test=lambda s: False)
    env.reset(options={"pose": (0.12, 0.0, math.pi)})
    _, reward, terminated, _, info = env.step(ACTIONS.index("F"))
    assert (reward, terminated, info["outcome"], info["abort_reason"]) == (
        0.0,
        True,
        "aborted",
        "collision",
    )


def test_leaving_the_workspace_aborts() -> None:
    env = DockForwardEnv(**EXACT)
    env.reset(options={"pose": (0.64, 0.0, math.pi)})
    _, _, terminated, _, info = env.step(ACTIONS.index("B"))
    assert terminated and info["abort_reason"] == "workspace"


def test_losing_the_markers_observes_not_detected_then_aborts() -> None:
    env = DockForwardEnv(**EXACT, max_lost_steps=2)
    env.reset(options={"pose": (0.40, 0.0, math.pi)})
    seen = []
    for _ in range(10):  # turning left until the markers leave the field of view
        obs, _, terminated, _, info = env.step(ACTIONS.index("TL"))
        seen.append((obs, {1, 2} <= set(info["visible"])))
        if terminated:
            break
    assert info["abort_reason"] == "landmark_lost"
    first_lost = [s for _, s in seen].index(False)
    assert len(seen) == first_lost + 2  # aborted on the 2nd step without the markers
    assert np.isfinite(seen[first_lost - 1][0]).all()
    # not a stale repeat: the "marker not detected" state, which the preset maps
    # to its absent values
    assert np.isnan(seen[-1][0]).all() and np.isnan(seen[first_lost][0]).all()
    assert env.observation_space.contains(seen[-1][0])
    assert not info["perceived_goal"]
    from dockrl.datasets.spec.discretizer import load_preset

    disc = load_preset("dock-forward").discretizer
    assert tuple(disc.digitize(seen[-1][0].astype(np.float64))) == disc.absent_bin


def test_forward_not_detected_leaks_no_ground_truth() -> None:
    """While a small marker is not detected the observation does not depend on the
    true pose (no stale state, no noise-free fallback)."""
    blind = {"miss_prob": 1.0}
    env = DockForwardEnv(perception_noise=blind)
    obs = [env.reset(options={"pose": p})[0] for p in ((0.40, 0.0, math.pi), (0.2, 0.1, 3.0))]
    for o in obs:
        assert np.isnan(o).all()
    o1 = env.step("F")[0]
    o2 = env.step("TL")[0]
    assert np.isnan(o1).all() and np.isnan(o2).all()


def test_losing_the_markers_does_not_abort_by_default() -> None:
    # the paper aborts only on leaving the workspace or colliding (and its
    # single-activation successes take 71 +- 59 steps, with markers lost on the way)
    env = DockForwardEnv(**EXACT)
    env.reset(options={"pose": (0.40, 0.0, math.pi)})
    for _ in range(12):  # 108 deg of turning: the markers are long out of view
        _, _, terminated, truncated, info = env.step(ACTIONS.index("TL"))
        assert not (terminated or truncated)
    assert not {1, 2} <= set(info["visible"])
    env.step(ACTIONS.index("TR"))  # turning back finds them again
    for _ in range(11):
        _, _, terminated, _, info = env.step(ACTIONS.index("TR"))
    assert not terminated and {1, 2} <= set(info["visible"])


def test_step_budget_truncates() -> None:
    env = DockForwardEnv(**EXACT, max_steps=4)
    env.reset(options={"pose": (0.40, 0.0, math.pi)})
    results = [env.step(ACTIONS.index(a)) for a in ("L", "R", "L", "R")]
    assert [r[3] for r in results] == [False, False, False, True]
    assert results[-1][4]["outcome"] == "aborted" and results[-1][4]["abort_reason"] == "max_steps"
    assert not results[-1][2]


def test_backward_at_contact_pose_and_absent_sentinel() -> None:
    env = DockBackwardEnv(**EXACT)
    obs, info = env.reset(options={"pose": BACKWARD.goal_pose})
    assert obs == pytest.approx([14.0, 14.0, math.pi / 2], abs=0.05)
    assert info["perceived_goal"]
    # facing away from the panel: the head saturates at its joint limit, markers lost
    obs, info = env.reset(options={"pose": (0.30, 0.0, 0.0)})
    assert np.isnan(obs[:2]).all() and np.isfinite(obs[2])
    assert env.observation_space.contains(obs)
    assert not info["perceived_goal"] and info["visible"] == []
    # the sentinel variant for NaN-averse consumers
    env = DockBackwardEnv(**EXACT, absent_value=ABSENT_SENTINEL)
    obs, _ = env.reset(options={"pose": (0.30, 0.0, 0.0)})
    assert obs[:2].tolist() == [ABSENT_SENTINEL, ABSENT_SENTINEL]
    assert env.observation_space.contains(obs)
    assert np.isnan(to_nan(obs)[:2]).all()


def test_backward_one_marker_absent() -> None:
    env = DockBackwardEnv(**EXACT)
    # close to the panel, the left marker is seen too obliquely to be detected
    obs, info = env.reset(options={"pose": (0.10, 0.06, math.pi / 2)})
    assert info["visible"] == [2]
    assert np.isnan(obs[0]) and 9.0 < obs[1] < 12.0


@pytest.mark.parametrize("bad", ["x", 1.0, math.inf])
def test_backward_bad_absent_value(bad: object) -> None:
    with pytest.raises(EvaluationError, match="absent_value: "):
        DockBackwardEnv(absent_value=bad)  # type: ignore[arg-type]


def test_backward_head_tracks_the_markers() -> None:
    env = DockBackwardEnv(**EXACT)
    # the hand-over leaves the head at 90°; the tracker re-centres on the image
    _, info = env.reset(options={"pose": (0.35, 0.10, math.pi / 2)})
    expected = (math.atan2(-0.10, -0.35) - math.pi / 2) % (2 * math.pi)
    assert info["head_pan"] == pytest.approx(expected, abs=math.radians(0.3))
    _, _, _, _, info = env.step("TL")  # the body turns 9° left: the head follows
    assert info["head_pan"] == pytest.approx(expected - math.radians(9.0), abs=math.radians(0.3))


def test_backward_lost_markers_leak_no_ground_truth() -> None:
    """While no marker is detected, the observation and the head pan do not depend on
    the true pose: two robots that move differently, both detecting nothing (every
    detection dropped), observe the same thing, and the head holds its angle."""
    blind = {"miss_prob": 1.0, "pan_track_deg": 0.0, "pan_encoder_deg": 0.0}
    envs = [DockBackwardEnv(perception_noise=blind) for _ in range(2)]
    obs = [env.reset(seed=5, options={"pose": (0.35, 0.05, math.pi / 2)})[0] for env in envs]
    np.testing.assert_array_equal(obs[0], obs[1])
    for a, b in (("TR", "TL"), ("L", "B"), ("TL", "F"), ("R", "TR")):
        oa, _, _, _, ia = envs[0].step(a)
        ob, _, _, _, ib = envs[1].step(b)
        assert ia["true_pose"] != ib["true_pose"]
        assert ia["visible"] == ib["visible"] == []
        np.testing.assert_array_equal(oa, ob)
        assert np.isnan(oa[:2]).all()
        assert ia["head_pan"] == ib["head_pan"] == BACKWARD.start_pan


def test_backward_head_holds_when_the_markers_leave_the_view() -> None:
    env = DockBackwardEnv(**EXACT)
    env.reset(options={"pose": (0.35, 0.05, math.pi / 2)})
    info: dict[str, object] = {}
    for _ in range(12):  # turn right until the markers leave the view
        _, _, _, _, info = env.step("TR")
        if not info["visible"]:
            break
    assert not info["visible"], "the markers were never lost"
    held = info["head_pan"]
    for a in ("R", "TR", "F"):
        obs, _, _, _, info = env.step(a)
        assert not info["visible"] and info["head_pan"] == held
        assert obs[2] == pytest.approx(held)


def test_backward_expert_route_docks() -> None:
    env = DockBackwardEnv(**EXACT)
    env.reset(options={"pose": (0.24, 0.05, math.pi / 2)})
    for a in ["L"] * 4 + ["B"] * 2:
        _, reward, terminated, _, info = env.step(ACTIONS.index(a))
        if terminated:
            break
    assert info["outcome"] == "success" and reward == 1.0
    assert info["true_pose"] == pytest.approx((0.14, 0.0, math.pi / 2), abs=1e-9)


def test_record_images_in_info_and_render() -> None:
    env = DockForwardEnv(render_size=(64, 48), record_images=True, render_mode="rgb_array")
    _, info = env.reset(seed=0)
    assert info["image"].shape == (48, 64, 3) and info["image"].dtype == np.uint8
    frame = env.render()
    assert frame is not None and frame.shape == (48, 64, 3) and frame.std() > 1.0
    env.close()


@pytest.mark.parametrize("cls", [DockForwardEnv, DockBackwardEnv])
def test_check_env_rendered(cls: type[DockEnv]) -> None:
    # no random marker drops: check_env compares observations with allclose (NaN != NaN)
    env = cls(perception="rendered", render_size=(320, 240), perception_noise={"miss_prob": 0.0})
    check_env(env, skip_render_check=True)
    env.close()


def test_true_poses_do_not_depend_on_the_perception_mode() -> None:
    envs = [DockForwardEnv(perception=m) for m in ("analytic", "rendered")]
    poses = []
    for env in envs:
        _, info = env.reset(seed=11)
        track = [info["true_pose"]]
        for a in (2, 0, 3, 4, 0):
            track.append(env.step(a)[4]["true_pose"])
        poses.append(track)
        env.close()
    assert poses[0] == poses[1]


def test_rendered_episode_sees_what_analytic_sees() -> None:
    env_r = DockForwardEnv(perception="rendered", **EXACT)
    env_a = DockForwardEnv(**EXACT)
    for env in (env_r, env_a):
        env.reset(options={"pose": (0.35, 0.02, math.pi)})
    for a in ("F", "F", "R", "TL", "F"):
        obs_r, *_, info_r = env_r.step(ACTIONS.index(a))
        obs_a, *_, info_a = env_a.step(ACTIONS.index(a))
        assert info_r["true_pose"] == info_a["true_pose"]
        # phi is the difference of two ~20 px marker heights: ~1 px = 1.5 cm of aliasing
        assert obs_r == pytest.approx(obs_a, rel=0.07, abs=2.0)
    env_r.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"perception": "magic"}, "perception: unknown mode 'magic'"),
        ({"max_steps": 0}, "max_steps: must be an integer >= 1"),
        ({"max_lost_steps": 0}, "max_lost_steps: must be an integer >= 1"),
        ({"render_mode": "human"}, "render_mode: unsupported 'human'"),
        ({"render_size": (8, 8)}, "render_size: must be within"),
        ({"render_size": "big"}, "render_size: expected"),
        ({"noise": {"bogus": 1}}, "noise: bogus: unknown key"),
        ({"perception_noise": 3}, "perception_noise: expected PerceptionNoise"),
        ({"marker_size": -0.03}, r"^marker_size: must be > 0 \(m\), got -0.03"),
        ({"marker_spacing": 0.02}, r"^marker_spacing: must be >= 0.045 m"),
        ({"marker_offset_y": 0.5}, r"^marker_offset_y: the pair must stay on the panel"),
        ({"marker_offset_y": "left"}, r"^marker_offset_y: expected a number \(m\), got 'left'"),
    ],
)
def test_bad_config_raises(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(EvaluationError, match=match):
        DockForwardEnv(**kwargs)  # type: ignore[arg-type]


def test_bad_reset_options_raise() -> None:
    env = DockForwardEnv()
    with pytest.raises(EvaluationError, match=r"options\.pose: expected 3 finite numbers"):
        env.reset(options={"pose": (0.1, 0.2)})
    with pytest.raises(EvaluationError, match=r"options\.pose: expected"):
        env.reset(options={"pose": "here"})
    with pytest.raises(EvaluationError, match="options: start: unknown reset option"):
        env.reset(options={"start": 1})
    assert parse_pose((1, 2, 3 * math.pi)) == pytest.approx((1.0, 2.0, -math.pi))


@given(
    x=st.floats(0.16, 0.45),
    y=st.floats(-0.08, 0.08),
    dyaw=st.floats(-0.2, 0.2),
)
@settings(max_examples=30, deadline=None)
def test_forward_state_is_mirror_symmetric(x: float, y: float, dyaw: float) -> None:
    """Mirroring the world (y -> -y, yaw -> -yaw) negates phi and alpha, keeps d:
    the `dock-forward` preset's mirror augmentation relies on it."""
    env = DockForwardEnv(**EXACT)
    obs, info = env.reset(options={"pose": (x, y, math.pi + dyaw)})
    mirrored, info_m = env.reset(options={"pose": (x, -y, -(math.pi + dyaw))})
    # visibility at the image margin is not exactly symmetric (the principal point
    # sits half a pixel off centre: CameraModel.pp_offset), the state is; a pose
    # where either misses a marker is rejected, and hypothesis fails the test when it
    # finds no pose that sees both (an env that never sees them would pass an `if`)
    assume({1, 2} <= set(info["visible"]) and {1, 2} <= set(info_m["visible"]))
    assert mirrored == pytest.approx([obs[0], -obs[1], -obs[2]], abs=1e-4)


def test_forward_action_mirror() -> None:
    """L/R and TL/TR are mirror images under y -> -y (the augmentation's swap)."""
    from dockrl.evaluation.envs.docking.robot import apply_action

    p = (0.3, 0.04, math.pi - 0.1)
    mp = (0.3, -0.04, -(math.pi - 0.1))
    for a, b in (("L", "R"), ("TL", "TR"), ("F", "F")):
        x, y, yaw = apply_action(p, a)
        mx, my, myaw = apply_action(mp, b)
        assert (mx, my) == pytest.approx((x, -y))
        assert math.cos(myaw) == pytest.approx(math.cos(yaw))
        assert math.sin(myaw) == pytest.approx(-math.sin(yaw))


def test_backward_mirror_symmetry() -> None:
    """The backward scene's marker geometry is symmetric under (x, y, yaw) ->
    (x, -y, pi - yaw): sizes swap, head_pan -> pi - pan (about 90°), and the
    actions map F<->B, TL<->TR with L, R unchanged (the charging block behind
    the contact pose is not symmetric)."""
    from dockrl.evaluation.envs.docking.robot import apply_action

    env = DockBackwardEnv(**EXACT)

    def mirror(p: tuple[float, float, float]) -> tuple[float, float, float]:
        return (p[0], -p[1], math.pi - p[2])

    p = (0.30, 0.08, math.pi / 2 + 0.1)
    s, _ = env.reset(options={"pose": p})
    sm, _ = env.reset(options={"pose": mirror(p)})
    assert sm == pytest.approx([s[1], s[0], math.pi - s[2]], abs=1e-4)
    swap = {"F": "B", "B": "F", "L": "L", "R": "R", "TL": "TR", "TR": "TL"}
    for a, b in swap.items():
        q, qm = mirror(apply_action(p, a)), apply_action(mirror(p), b)
        assert qm[:2] == pytest.approx(q[:2]) and math.cos(qm[2] - q[2]) == pytest.approx(1.0)


def test_perception_noise_false_is_exact_in_analytic_mode() -> None:
    env = DockForwardEnv(noise=False, perception_noise=False)
    a = [env.reset(seed=s, options={"pose": (0.30, 0.02, math.pi)})[0] for s in range(5)]
    assert all(np.array_equal(a[0], x) for x in a)
    exact = DockForwardEnv(**EXACT).reset(options={"pose": (0.30, 0.02, math.pi)})[0]
    np.testing.assert_array_equal(a[0], exact)
    # an explicitly given model keeps its own corner noise
    noisy = AnalyticModel(corner_px=0.5)
    env = DockForwardEnv(noise=False, perception_noise=False, analytic_model=noisy)
    b = [env.reset(seed=s, options={"pose": (0.30, 0.02, math.pi)})[0] for s in range(5)]
    assert len({x.tobytes() for x in b}) == 5


# --- the station's marker geometry (env parameters) --------------------------
def test_marker_spacing_and_size_reach_the_perceived_state() -> None:
    pose = (0.30, 0.0, math.pi - 0.1)
    obs = {}
    for spacing, size in ((0.07, 0.03), (0.10, 0.03), (0.10, 0.02)):
        env = DockForwardEnv(marker_spacing=spacing, marker_size=size, **EXACT)
        obs[spacing, size], _ = env.reset(options={"pose": pose})
    # phi = d_left - d_right = spacing * sin(yaw error) (cm): it scales with the spacing
    assert abs(obs[0.07, 0.03][1]) == pytest.approx(7.0 * math.sin(0.1), rel=0.02)
    assert abs(obs[0.10, 0.03][1]) == pytest.approx(10.0 * math.sin(0.1), rel=0.02)
    # the perceived distance divides by the marker's own size: the same d for 2 and 3 cm
    assert obs[0.10, 0.02] == pytest.approx(obs[0.10, 0.03], abs=2e-3)  # 3/2 x if not


def test_marker_offset_moves_the_pan_but_not_the_goal_cell() -> None:
    gx = BACKWARD.goal_pose[0]
    pans = {}
    for offset in (0.01, 0.03):
        env = DockBackwardEnv(marker_offset_y=offset, **EXACT)
        obs, info = env.reset(options={"pose": BACKWARD.goal_pose})
        # the head centres the pair, which sits `offset` along the panel from the contacts
        assert obs[2] == pytest.approx(math.pi / 2 - math.atan2(offset, gx), abs=1e-4)
        pans[offset] = info["perceived_goal"]
    # the goal test is the preset's cell (pan 83.3-96.7 deg): 1 cm stays in it, 3 cm not
    assert pans == {0.01: True, 0.03: False}
    # random starts are about the markers' centre
    env = DockBackwardEnv(marker_offset_y=0.03)
    ref = DockBackwardEnv()
    _, info = env.reset(seed=5)
    _, info_ref = ref.reset(seed=5)
    assert info["true_pose"][1] == pytest.approx(info_ref["true_pose"][1] + 0.03)


def test_the_rendered_world_draws_the_geometry() -> None:
    geometry = {"marker_size": 0.04, "marker_spacing": 0.10}
    env_r = DockForwardEnv(perception="rendered", **geometry, **EXACT)
    env_a = DockForwardEnv(**geometry, **EXACT)
    default = DockForwardEnv(**EXACT)
    pose = (0.35, 0.0, math.pi)
    try:
        seen = env_r._perception.detect(pose, 0.0, None)
    finally:
        env_r.close()
    want = env_a._analytic.visible(pose, 0.0)
    old = default._analytic.visible(pose, 0.0)
    assert sorted(seen) == sorted(want) == [0, 1, 2]
    for mid in (1, 2):
        assert np.abs(seen[mid] - want[mid]).max() < 1.5
        assert np.abs(seen[mid] - old[mid]).max() > 5.0  # not the default station


def test_gym_make_takes_the_geometry() -> None:
    import gymnasium as gym

    import dockrl.evaluation.tasks.registration  # noqa: F401

    env = gym.make("dockrl/DockBackward-v0", marker_spacing=0.09, marker_offset_y=0.01)
    ys = sorted(m.y for m in env.unwrapped.scenario.markers if m.marker_id in (1, 2))  # type: ignore[attr-defined]
    assert ys == pytest.approx([-0.035, 0.055])
    assert DockBackwardEnv.scenario is BACKWARD  # the class's station is untouched
