"""refine/hub_store: each arm's revisions on its branch, tagged per iteration."""

import json

import pytest

from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import HubError
from dockrl.pipeline.refine.hub_store import HubStore
from tests.pipeline.refine.support import small_dataset


def test_hub_store_commits_arms_on_branches_with_tags_and_lineage(tmp_path):
    hub = Hub(tmp_path / "hub")
    base = small_dataset(tmp_path / "base", [[[0, 0]]])
    store = HubStore(hub, "lab/dock")
    local, spec = store.base(base)
    assert spec.startswith("lab/dock@") and local == base
    assert store.base(base)[1] == spec  # unchanged content: same revision
    ds1 = small_dataset(tmp_path / "it1", [[[0, 0]], [[1, 1]]])
    lineage = {"params": {"iteration": 1}, "inputs": [str(tmp_path / "r.mcap")]}
    t1 = store.commit(ds1, "takeover", "iteration-1", spec, lineage)
    c1 = store.commit(ds1, "random", "iteration-1", spec, lineage)
    rev = hub.resolve("lab/dock@takeover-iteration-1")
    assert t1 == f"lab/dock@{rev.short}"
    assert rev.stage == "refine" and rev.params == {"iteration": 1} and rev.inputs == ["r.mcap"]
    assert list(rev.parents) == [hub.resolve(spec).id]
    assert hub.resolve("lab/dock@random-iteration-1").short == c1.partition("@")[2]
    assert hub.branches("lab/dock")["refine-takeover"] == rev.id
    lineage_json = json.loads((hub.materialize(t1) / "meta" / "dockrl.json").read_text())
    assert lineage_json["lineage"]["stage"] == "refine"
    with pytest.raises(HubError, match=r"iteration-1: tag: already exists"):
        ds2 = small_dataset(tmp_path / "it2", [[[3, 3]]])
        store.commit(ds2, "takeover", "iteration-1", t1, lineage)
    # a hub ref of another repo is copied into the refine repo
    other = HubStore(hub, "lab/copy")
    local2, spec2 = other.base(t1)
    assert spec2.startswith("lab/copy@") and DatasetReader(local2).num_episodes == 2


def test_a_new_run_on_a_repo_with_earlier_runs_claims_names_of_its_own(tmp_path):
    hub = Hub(tmp_path / "hub")
    base = small_dataset(tmp_path / "base", [[[0, 0]]])
    first = HubStore(hub, "lab/dock", tag_prefix="x-")
    assert first.claim_prefix(("takeover", "random")) == "x-"  # an empty repo: as asked
    _, spec = first.base(base)
    ds1 = small_dataset(tmp_path / "it1", [[[0, 0]], [[1, 1]]])
    first.commit(ds1, "takeover", "iteration-1", spec, {})
    second = HubStore(hub, "lab/dock", tag_prefix="x-")
    assert second.names_taken(("takeover", "random"), "x-") == [
        "branch x-refine-takeover",
        "tag x-takeover-iteration-1",
    ]
    assert second.claim_prefix(("takeover", "random")) == "x-run2-" == second.tag_prefix
    # the second run's commits, from the same base, go through (they failed before:
    # the branch head was no ancestor of the base, and the tag existed)
    second.commit(ds1, "takeover", "iteration-1", spec, {})
    assert hub.resolve("lab/dock@x-run2-takeover-iteration-1").parents == (hub.resolve(spec).id,)
    third = HubStore(hub, "lab/dock", tag_prefix="x-")
    assert third.claim_prefix(("takeover",)) == "x-run3-"
    assert HubStore(hub, "lab/dock").claim_prefix(("random",)) == ""  # other names are free
