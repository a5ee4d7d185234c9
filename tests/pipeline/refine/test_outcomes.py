import math

import numpy as np
import pytest

from dockrl.errors import PipelineError
from dockrl.pipeline.refine.outcomes import (
    EpisodeOutcomes,
    EpisodePath,
    demos_to_target,
    paired_columns,
)


def test_outcomes_with_paths_round_trip_through_json_with_nan():
    path = EpisodePath(
        np.zeros((3, 3)),
        np.array([[1.0, np.nan, 2.0], [1.0, 2.0, 3.0], [0.0, 0.0, 0.0]]),
        ("L", "R"),
        (False, True, False),
        (False, False, True),
    )
    ev = EpisodeOutcomes(
        np.ones((2, 3)), ("success", "aborted"), (4, 2), np.full((2, 3), 0.5), {1: path}
    )
    d = ev.to_dict()
    assert d["paths"]["1"]["perceived"][0] == [1.0, None, 2.0]
    back = EpisodeOutcomes.from_dict(d)
    assert back.outcomes == ev.outcomes and np.array_equal(back.poses, ev.poses)
    assert math.isnan(back.paths[1].perceived[0, 1]) and back.paths[1].unlearnt == path.unlearnt
    assert back.paths[1].lost == (False, False, True)
    assert back.failed() == [1] and ev.success_rate == 0.5


def test_bad_paths_and_mismatched_arms_raise():
    with pytest.raises(PipelineError, match=r"need steps \+ 1 = 3 poses/states/flags, got 2/3/3"):
        EpisodePath(np.zeros((2, 3)), np.zeros((3, 3)), ("F", "F"), (False,) * 3)
    with pytest.raises(PipelineError, match=r"path: lost: need 3 flags, got 1"):
        EpisodePath(np.zeros((3, 3)), np.zeros((3, 3)), ("F", "F"), (False,) * 3, (True,))
    with pytest.raises(PipelineError, match=r"paths: episode 5 out of range"):
        path = EpisodePath(np.zeros((1, 3)), np.zeros((1, 3)), (), (False,))
        EpisodeOutcomes(np.zeros((1, 3)), ("aborted",), (0,), paths={5: path})
    a = EpisodeOutcomes(np.zeros((2, 1)), ("success", "aborted"), (1, 1))
    b = EpisodeOutcomes(np.zeros((1, 1)), ("success",), (1,))
    with pytest.raises(PipelineError, match=r"evaluated on 2 and 1 starts"):
        paired_columns(a, b, "random")


def test_paired_columns_count_discordant_pairs():
    a = EpisodeOutcomes(np.zeros((4, 1)), ("success", "success", "aborted", "success"), (1,) * 4)
    b = EpisodeOutcomes(np.zeros((4, 1)), ("success", "aborted", "success", "aborted"), (1,) * 4)
    cols = paired_columns(a, b, "random")
    assert (cols["diff_wins"], cols["diff_losses"]) == (2, 1)
    assert cols["diff_vs_control"] == pytest.approx(0.25)
    assert cols["diff_ci"][0] < 0.25 < cols["diff_ci"][1]


def test_demos_to_target_uses_the_first_iteration_reaching_it():
    rows = [
        {"iteration": 2, "demos_added": 10, "success_rate": 0.95},
        {"iteration": 1, "demos_added": 5, "success_rate": 0.9},
        {"iteration": 0, "demos_added": 0, "success_rate": 0.5},
    ]
    assert demos_to_target(rows, 0.9) == 5
    assert demos_to_target(rows, 0.99) is None
