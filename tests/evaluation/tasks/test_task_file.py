"""Tests of the task file (parsing, one-line errors naming file and key) and its env."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dockrl.errors import TaskFileError
from dockrl.evaluation.tasks.gym_task import TaskEnv, TaskEnvFactory, check_task, judge
from dockrl.evaluation.tasks.registry import resolve_task, task_from_definition
from dockrl.evaluation.tasks.task_file import load_task_file, parse_task_text

ROOT = Path(__file__).resolve().parents[3]
MOUNTAINCAR = ROOT / "examples" / "mountaincar" / "task.toml"

BASE = """
name = "t"
[env]
id = "MountainCar-v0"
max_episode_steps = 30
[state]
position = "observation[0]"
velocity = "observation[1]"
[actions]
LEFT = 0
RIGHT = 2
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "task.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_example_file_parses_and_its_env_runs() -> None:
    d = load_task_file(MOUNTAINCAR)
    assert d.name == "mountaincar" and d.state_names == ("position", "velocity")
    assert d.action_names == ("LEFT", "NONE", "RIGHT") and d.max_episode_steps == 200
    env = TaskEnvFactory(d)()
    obs, info = env.reset(seed=3)
    assert np.allclose(env.to_state(obs), obs) and info["true_pose"] == env.to_state(obs).tolist()
    steps = 0
    while True:  # always RIGHT never climbs the hill: the time limit ends it as an abort
        obs, _r, term, trunc, info = env.step(2)
        steps += 1
        if term or trunc:
            break
    assert steps == 200 and info["outcome"] == "aborted" and info["abort_reason"] == "time_limit"
    env.close()


def test_differences_and_dict_paths() -> None:
    text = BASE.replace(
        'velocity = "observation[1]"', 'velocity = "observation[1] - observation[0]"'
    )
    d = parse_task_text(text, "task.toml")
    env = TaskEnv(d)
    obs, _ = env.reset(seed=0)
    assert env.to_state(obs)[1] == pytest.approx(float(obs[1]) - float(obs[0]))
    comp = parse_task_text(
        BASE.replace('"observation[0]"', '"desired_goal[1] - achieved_goal[1]"'), "x.toml"
    ).state[0]
    from dockrl.evaluation.tasks.gym_task import component_value

    obs_dict = {"desired_goal": np.array([0.0, 2.5]), "achieved_goal": np.array([0.0, 1.0])}
    assert component_value(comp, obs_dict, "x.toml") == pytest.approx(1.5)
    with pytest.raises(TaskFileError, match=r"x.toml: state.position: .*has no 'desired_goal'"):
        component_value(comp, {"achieved_goal": np.zeros(2)}, "x.toml")


def test_outcome_rules() -> None:
    d = parse_task_text(
        BASE + '[outcome]\nsuccess = "reward"\nreward_threshold = 1.0\n'
        '[outcome.aborts]\nterminated = "hole"\n"info.crashed" = "crash"\n',
        "t.toml",
    )
    assert judge(d, 1.0, True, False, {}) == ("success", None)
    assert judge(d, 0.0, True, False, {}) == ("aborted", "hole")
    assert judge(d, 0.0, False, False, {"crashed": True}) == ("aborted", "crash")
    assert judge(d, 0.0, False, True, {}) == ("aborted", "truncated")
    assert judge(d, 0.0, False, False, {}) == (None, None)
    info = parse_task_text(BASE + '[outcome]\nsuccess = "info.is_success"\n', "t.toml")
    assert judge(info, 0.0, False, False, {"is_success": 1.0}) == ("success", None)


def test_resolve_task_takes_ids_and_files() -> None:
    assert resolve_task("gridworld").definition is None
    task = resolve_task(str(MOUNTAINCAR))
    assert task.id == "mountaincar" and task.definition is not None
    assert task.gym_id == "dockrl-task/mountaincar" and task.state_names == ("position", "velocity")
    assert task_from_definition(task.definition).entry_point == task.entry_point


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (("MountainCar-v0", "NoSuchEnv-v9"), r"task.toml: env.id: cannot make 'NoSuchEnv-v9'"),
        (
            ('id = "MountainCar-v0"', 'entry_point = "no_such_pkg.mod:Env"'),
            r"task.toml: env.entry_point: cannot import 'no_such_pkg.mod'",
        ),
        (
            ('"observation[1]"', '"observation[5]"'),
            r"task.toml: state.velocity: observation has no 5",
        ),
        (("RIGHT = 2", "RIGHT = 7"), r"task.toml: actions.RIGHT: index 7 is outside"),
        (("RIGHT = 2", "RIGHT = [0.5, 1.0]"), r"task.toml: actions"),
        (("[actions]", "[actions]\nUP = 1\n[nope]"), r"task.toml: nope: unknown key"),
    ],
)
def test_bad_task_files_name_file_and_key(
    tmp_path: Path, edit: tuple[str, str], match: str
) -> None:
    path = write(tmp_path, BASE.replace(*edit))
    with pytest.raises(TaskFileError, match=match):
        check_task(load_task_file(path))


def test_box_prototypes_are_checked_against_the_space(tmp_path: Path) -> None:
    text = BASE.replace("MountainCar-v0", "MountainCarContinuous-v0")
    ok = text.replace("LEFT = 0\nRIGHT = 2", "LEFT = [-1.0]\nRIGHT = [1.0]")
    check_task(parse_task_text(ok, "t.toml"))
    wide = ok.replace("[1.0]", "[3.0]")
    with pytest.raises(TaskFileError, match=r"t.toml: actions.RIGHT: \[3.0\] is outside"):
        check_task(parse_task_text(wide, "t.toml"))
    shape = ok.replace("[1.0]", "[1.0, 0.0]")
    with pytest.raises(TaskFileError, match=r"t.toml: actions: vectors of one length"):
        parse_task_text(shape, "t.toml")
    two = ok.replace("[-1.0]", "[-1.0, 0.0]").replace("[1.0]", "[1.0, 0.0]")
    with pytest.raises(TaskFileError, match=r"t.toml: actions.LEFT: shape \(2,\) does not fit"):
        check_task(parse_task_text(two, "t.toml"))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("name = 1", r"t.toml: name: must be a non-empty string"),
        (BASE.replace('name = "t"', ""), r"t.toml: name: missing"),
        (BASE.replace("[state]", "[state]\nnames = ['a']"), r"t.toml: state.names: only with"),
        (BASE + '[outcome]\nsuccess = "won"\n', r"t.toml: outcome.success: 'won': one of"),
        (BASE + '[outcome]\nsuccess = "reward"\n', r"t.toml: outcome.reward_threshold"),
        (BASE + "[operator]\nfunction = 'act'\n", r"t.toml: operator.function: 'act'"),
        ("x = [", r"t.toml: not valid TOML"),
    ],
)
def test_parse_errors(text: str, match: str) -> None:
    with pytest.raises(TaskFileError, match=match):
        parse_task_text(text, "t.toml")


def test_env_raising_mid_episode_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "boom.py").write_text(
        "import gymnasium as gym\nimport numpy as np\n"
        "class Boom(gym.Env):\n"
        "    observation_space = gym.spaces.Box(-1.0, 1.0, (2,))\n"
        "    action_space = gym.spaces.Discrete(2)\n"
        "    def reset(self, *, seed=None, options=None):\n"
        "        super().reset(seed=seed)\n        self.t = 0\n"
        "        return np.zeros(2, np.float32), {}\n"
        "    def step(self, a):\n        self.t += 1\n"
        "        if self.t == 3:\n            raise RuntimeError('motor fault')\n"
        "        return np.zeros(2, np.float32), 0.0, False, False, {}\n",
        encoding="utf-8",
    )
    text = BASE.replace('id = "MountainCar-v0"', 'entry_point = "boom.py:Boom"').replace(
        "RIGHT = 2", "RIGHT = 1"
    )
    env = TaskEnv(load_task_file(write(tmp_path, text)))
    env.reset(seed=4)
    env.step(0)
    env.step(1)
    with pytest.raises(
        TaskFileError,
        match=r"task.toml: env boom.py:Boom: step 3 raised "
        r"RuntimeError: motor fault \(reset seed 4\)",
    ):
        env.step(0)


def test_replay_reaches_a_recorded_step_and_detects_nondeterminism(tmp_path: Path) -> None:
    from dockrl.evaluation.tasks.gym_task import replay_prefix

    env = TaskEnvFactory(load_task_file(MOUNTAINCAR))()
    obs, _ = env.reset(seed=11)
    states, actions = [env.to_state(obs).tolist()], [0, 0, 2, 2, 1]
    for a in actions:
        obs, *_ = env.step(a)
        states.append(env.to_state(obs).tolist())
    again, _ = replay_prefix(env, 11, actions[:3], states, where="episode 4")
    assert env.to_state(again).tolist() == states[3]
    with pytest.raises(
        TaskFileError,
        match=r"episode 4: .*task.toml: env MountainCar-v0 is not "
        r"deterministic under replay: after reset\(seed=12\) and 0 recorded",
    ):
        replay_prefix(env, 12, actions, states, where="episode 4")
    states[2] = [states[2][0] + 0.01, states[2][1]]
    with pytest.raises(TaskFileError, match=r"and 2 recorded actions the state is"):
        replay_prefix(env, 11, actions, states, where="episode 4")
    env.close()
