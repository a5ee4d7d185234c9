import numpy as np
import pytest

from dockrl.errors import PipelineError
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.outcomes import EpisodeOutcomes, EpisodePath
from dockrl.pipeline.refine.strategies import (
    PlanContext,
    Request,
    check_strategies,
    failure_step,
    plan_requests,
    takeover_step,
)

WS = Workspace(("x", "y"), (0.0, 0.0), (1.0, 1.0))


def _path(n: int, unlearnt_at: int | None = None) -> EpisodePath:
    poses = np.column_stack([np.linspace(0.1, 0.5, n + 1), np.zeros(n + 1)])
    flags = tuple(i == unlearnt_at for i in range(n + 1))
    return EpisodePath(poses, poses + 1.0, ("F",) * n, flags)


def _ctx(seed: int = 0, back: int = 3) -> PlanContext:
    return PlanContext(WS, (2, 2), np.random.default_rng(seed), back=back)


def test_takeover_step_prefers_the_first_unlearnt_state_else_k_steps_back():
    assert takeover_step(_path(10, unlearnt_at=4), 3) == (4, "unlearnt")
    assert takeover_step(_path(10), 3) == (7, "before-failure")
    assert takeover_step(_path(2), 3) == (0, "before-failure")  # never before the start
    # the state the episode ended in is not a take-over point
    assert takeover_step(_path(4, unlearnt_at=4), 1) == (3, "before-failure")


def test_an_episode_that_lost_the_landmarks_failed_where_it_lost_them_for_the_last_time():
    p = _path(10)
    lost = tuple(i in (2, 6, 7, 8, 9, 10) for i in range(11))  # seen again at 3-5, then lost
    drifting = EpisodePath(p.poses, p.perceived, p.actions, p.unlearnt, lost)
    assert failure_step(drifting) == 6
    assert takeover_step(drifting, 3) == (3, "before-failure")  # seen there
    assert takeover_step(drifting, 8) == (0, "before-failure")
    # lost at some point but seen at the end (a collision): the end is the failure
    seen_at_end = EpisodePath(p.poses, p.perceived, p.actions, p.unlearnt, (*lost[:10], False))
    assert failure_step(seen_at_end) == 10


def test_takeover_plans_one_request_per_failed_episode_at_most():
    ev = EpisodeOutcomes(
        np.zeros((4, 2)),
        ("success", "aborted", "false_positive", "aborted"),
        (5, 5, 5, 5),
        paths={1: _path(5, 2), 2: _path(5), 3: _path(5, 0)},
    )
    reqs = plan_requests("takeover", 10, ev, _ctx(back=1))
    assert sorted(r.provenance["episode"] for r in reqs) == [1, 2, 3]
    by_ep = {r.provenance["episode"]: r for r in reqs}
    assert by_ep[1].provenance["step"] == 2 and by_ep[1].provenance["reason"] == "unlearnt"
    assert by_ep[2].provenance["step"] == 4 and by_ep[2].provenance["reason"] == "before-failure"
    assert by_ep[2].provenance["outcome"] == "false_positive"
    assert by_ep[2].pose == pytest.approx(tuple(ev.paths[2].poses[4]))
    assert by_ep[2].provenance["perceived_state"] == pytest.approx(ev.paths[2].perceived[4])
    two = plan_requests("takeover", 2, ev, _ctx(seed=1))
    assert len(two) == 2 and len({r.provenance["episode"] for r in two}) == 2
    assert plan_requests("takeover", 3, ev, _ctx(seed=1)) == plan_requests(
        "takeover", 3, ev, _ctx(seed=1)
    )


def test_random_and_failed_starts_plan_n_requests_inside_the_workspace():
    ev = EpisodeOutcomes(np.array([[0.1, 0.1], [0.9, 0.9]]), ("aborted", "success"), (1, 1))
    for strategy in ("random", "failed-starts"):
        reqs = plan_requests(strategy, 4, ev, _ctx())
        assert len(reqs) == 4 and all(r.strategy == strategy for r in reqs)
        starts = np.array([r.start for r in reqs])
        assert ((starts >= 0) & (starts <= 1)).all()
        assert all(r.pose == r.start for r in reqs)  # identity pose map
    failed = np.array([r.start for r in plan_requests("failed-starts", 4, ev, _ctx())])
    assert (failed < 0.5).all()  # inside the one failed cell


def test_requests_round_trip_and_bad_strategies_raise():
    r = Request((0.1, 0.2, 3.0), (0.4, 0.0, 0.1), {"strategy": "takeover", "step": 3})
    assert Request.from_dict(r.to_dict()) == r
    with pytest.raises(PipelineError, match=r"refine: strategy: dagger: unknown"):
        plan_requests("dagger", 1, EpisodeOutcomes(np.zeros((0, 2)), (), ()), _ctx())
    assert check_strategies(["random"]) == ("random",)
