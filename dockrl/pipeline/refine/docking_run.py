"""``dockrl refine --env``: a refine run on the docking simulator, start to report.

:func:`run_refine` checks the output directory (never one holding the
dataset or the hub), settles the run's settings (a started run's own from
``DIR/state.json``, and hub names of its own), checks the dataset's actions
are the env's, runs (or, with recordings, resumes) the loop built by
:func:`~dockrl.pipeline.refine.docking.build_docking_refiner` and writes the
report with the docking sections (:mod:`dockrl.pipeline.refine.report_sections`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from dockrl.errors import PipelineError
from dockrl.evaluation.report import ReportPaths
from dockrl.executors import using_executor
from dockrl.pipeline.refine.docking import build_docking_refiner
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.hub_store import HubStore, default_repo
from dockrl.pipeline.refine.loop import RefineConfig, RefineResult, load_config
from dockrl.pipeline.refine.options import RefineOptions
from dockrl.pipeline.refine.outdir import STATE_FILE, check_resume, check_run_out
from dockrl.pipeline.refine.report import write_refine_report
from dockrl.pipeline.refine.report_sections import docking_sections
from dockrl.progress import Progress, say


def _has_cameras(dataset: str | Path, hub: Any) -> bool:
    """Whether the base dataset has image/video features (recordings need a camera)."""
    from dockrl.datasets.hub.store import resolve_dataset
    from dockrl.datasets.lerobot.reader import DatasetReader

    info = DatasetReader(resolve_dataset(str(dataset), hub=hub)).info
    return any(f.dtype in ("video", "image") for f in info.features.values())


def _check_actions(dataset: str | Path, hub: Any, env: str) -> None:
    """PipelineError before any work when the dataset's actions are not the env's."""
    from dockrl.datasets.hub.store import resolve_dataset
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.evaluation.envs.docking.robot import ACTIONS

    found = DatasetReader(resolve_dataset(str(dataset), hub=hub)).sidecar.action_names
    names = list(found) if found is not None else None
    if names is not None and names != list(ACTIONS):
        msg = f"{dataset}: meta/dockrl.json: actions: {names} are not the {env} actions {ACTIONS}"
        raise PipelineError(msg)


def _settle(
    dataset: str | Path,
    out: Path,
    config: RefineConfig,
    options: RefineOptions,
    hub: Any,
    resuming: bool,
    overwrite: bool,
    progress: Progress | None,
) -> tuple[RefineConfig, RefineOptions, HubStore]:
    """The run's loop config, options and hub store: a started run's own settings
    (resumed, or an interrupted run's hub names), else the given ones with names in
    the hub of their own; ``config.params["run"]`` keeps them."""
    if resuming:
        config = load_config(out)
        options = options.resumed(dict(config.params.get("run", {})))
    fresh = not resuming and (overwrite or not (out / STATE_FILE).is_file())
    if not resuming:
        check_run_out(out, overwrite, Path(str(dataset)).expanduser(), hub.root)
        if not fresh:  # continuing an interrupted run: under the names it chose
            saved = load_config(out).params.get("run", {})
            options = replace(options, tag_prefix=saved.get("tag_prefix", options.tag_prefix))
    store = HubStore(hub, options.repo or default_repo(dataset), tag_prefix=options.tag_prefix)
    if fresh and store.claim_prefix(config.arms) != options.tag_prefix:
        options = replace(options, tag_prefix=store.tag_prefix)
        say(
            progress,
            "refine",
            f"{store.repo}: earlier refine runs there; this one's tags "
            f"and branches start with {options.tag_prefix!r}",
        )
    config = replace(config, params={**config.params, "run": options.run_params(store.repo)})
    return config, options, store


def _report(
    result: RefineResult, workspace: Workspace, dataset: str | Path, o: RefineOptions, repo: str
) -> ReportPaths:
    meta = {"dataset": str(dataset), "env": o.env, "repo": repo, "activation": o.activation}
    return write_refine_report(
        result,
        workspace,
        title=f"Incremental refinement: {dataset} ({o.env}, {o.activation} activation)",
        metadata=meta,
        extra=docking_sections(),
    )


def run_refine(
    dataset: str | Path,
    out_dir: Path | str,
    config: RefineConfig,
    options: RefineOptions,
    *,
    hub: Any = None,
    recordings: Sequence[Path] = (),
    overwrite: bool = False,
    progress: Progress | None = None,
) -> tuple[RefineResult, ReportPaths]:
    """Run (or with ``recordings`` resume) a refine run and write its report.

    ``out_dir`` holding a refine run continues it; any other non-empty
    ``out_dir`` is refused before any work unless ``overwrite``, which
    replaces it (a refine run too) by a new run.

    The evaluations of every iteration run on ``options.executor``.

    On resume the run's own settings (env, activation, operator, perception,
    trials, repo, tag prefix and the loop config) come from ``DIR/state.json``;
    the ones given again are ignored. A new run whose branches or tags
    (``<tag_prefix>refine-<arm>``, ``<tag_prefix><arm>-iteration-<k>``) already
    exist in ``repo`` from an earlier run takes the first free
    ``<tag_prefix>run<k>-`` instead (:meth:`HubStore.claim_prefix`).
    """
    from dockrl.datasets.hub.store import Hub

    out = Path(out_dir)
    check_resume(recordings, overwrite)
    hub_obj = hub if isinstance(hub, Hub) else Hub(hub)
    config, o, store = _settle(
        dataset, out, config, options, hub_obj, bool(recordings), overwrite, progress
    )
    record = "rendered" if _has_cameras(dataset, hub_obj) else None
    with using_executor(o.executor, workers=o.workers, address=o.address) as ex:
        refiner, workspace = build_docking_refiner(
            o, out, config, store, record_perception=record, executor=ex
        )
        refiner.progress = progress
        if recordings:
            result = refiner.resume(list(recordings))
        else:
            _check_actions(dataset, hub_obj, o.env)
            local, spec = store.base(dataset)
            result = refiner.run(local, spec, overwrite=overwrite)
    return result, _report(result, workspace, dataset, o, store.repo)
