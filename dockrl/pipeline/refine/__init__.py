"""The incremental refinement loop: the loop itself (:mod:`.loop`), failure
regions, the arms' strategies (take-over, failed starts, random), the
measurements (held-out starts, paired differences), the data it appends,
human requests, its report; the data stages every run shares (:mod:`.wiring`),
the options of a run (:mod:`.options`), and the runs on the docking simulator
(:mod:`.docking`, :mod:`.docking_run`, :mod:`.report_sections`), on a task
file's env (:mod:`.task`) and on a robot (:mod:`.robot`). Imports the stages,
never the runner.

Front door: :func:`run_refine` (docking, :class:`RefineOptions`),
:func:`run_task_refine` (a task file, :class:`TaskRefineOptions`),
:func:`run_robot_refine` (robot runs, :class:`RobotSettings`), each with the
loop's :class:`RefineConfig`, returning a :class:`RefineResult`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dockrl._exports import lazy_exports

if TYPE_CHECKING:
    from dockrl.pipeline.refine.docking_run import run_refine
    from dockrl.pipeline.refine.loop import RefineResult
    from dockrl.pipeline.refine.options import RefineConfig, RefineOptions, TaskRefineOptions
    from dockrl.pipeline.refine.robot import RobotSettings, run_robot_refine
    from dockrl.pipeline.refine.task import run_task_refine

#: Each exported name and the module that defines it (imported on first use).
_EXPORTS = {
    "run_refine": "dockrl.pipeline.refine.docking_run",
    "RefineConfig": "dockrl.pipeline.refine.options",
    "RefineResult": "dockrl.pipeline.refine.loop",
    "RefineOptions": "dockrl.pipeline.refine.options",
    "TaskRefineOptions": "dockrl.pipeline.refine.options",
    "RobotSettings": "dockrl.pipeline.refine.robot",
    "run_robot_refine": "dockrl.pipeline.refine.robot",
    "run_task_refine": "dockrl.pipeline.refine.task",
}
__all__ = [
    "RefineConfig",
    "RefineOptions",
    "RefineResult",
    "RobotSettings",
    "TaskRefineOptions",
    "run_refine",
    "run_robot_refine",
    "run_task_refine",
]


__getattr__ = lazy_exports(__name__, _EXPORTS)
