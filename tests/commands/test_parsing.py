"""dockrl.commands.parsing: the CLI mini-languages, errors naming the flags."""

from __future__ import annotations

import pytest

from dockrl.commands.parsing import parse_episode_list, parse_goal, parse_noise, parse_sigma
from dockrl.errors import EvaluationError, PipelineError, SpecError, TrainingError


def test_parse_sigma() -> None:
    assert parse_sigma("0.5") == 0.5
    assert parse_sigma("0.85,0.85,1.2") == (0.85, 0.85, 1.2)
    with pytest.raises(TrainingError, match=r"^--sigma: expected numbers separated by commas"):
        parse_sigma("wide")


def test_parse_goal() -> None:
    assert parse_goal("3,4") == (3, 4)
    with pytest.raises(EvaluationError, match=r"^--goal: expected two integers x,y, got '12'"):
        parse_goal("12")


def test_parse_episode_list() -> None:
    assert parse_episode_list("") == [] and parse_episode_list(None) == []
    assert parse_episode_list("3, 1") == [3, 1]
    assert parse_episode_list("2,0-3,2", "--episodes") == [2, 0, 1, 3]
    with pytest.raises(PipelineError, match=r"^--plot-episodes: 'x' is not an episode index"):
        parse_episode_list("0,x")
    with pytest.raises(PipelineError, match=r"^--plot-episodes: '-1' is not an episode index"):
        parse_episode_list("-1")
    with pytest.raises(PipelineError, match=r"^--episodes: '4-2': empty range"):
        parse_episode_list("4-2", "--episodes")


def test_parse_noise() -> None:
    assert parse_noise("0.5") == 0.5
    assert parse_noise("d=1, alpha=0.02") == {"d": 1.0, "alpha": 0.02}
    assert parse_noise(None) is None
    for bad in ("d:1", "d=x", "=1"):
        with pytest.raises(SpecError, match=rf"^--noise: '{bad}': expected NAME=SIGMA"):
            parse_noise(bad)
