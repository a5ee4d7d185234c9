"""The CLI's renderer of progress events."""

from __future__ import annotations

import io

from rich.console import Console

from dockrl.commands.progress_display import ProgressDisplay
from dockrl.progress import ProgressEvent, Tally, say


def _console() -> tuple[Console, io.StringIO]:
    buf = io.StringIO()
    return Console(file=buf, force_terminal=False, width=120, color_system=None), buf


def test_one_bar_per_stage_and_unit_with_counts_and_the_latest_message() -> None:
    console, buf = _console()
    with ProgressDisplay(console=console, transient=False) as display:
        t = Tally(display, "discretize", "episodes", total=3)
        for i in range(3):
            t.advance(message=f"episode {i}")
        display(ProgressEvent("teleop-sim", "attempts", 5, None, "attempt 4: success"))
    out = buf.getvalue()
    assert "discretize episodes " in out and "3/3" in out  # full: the label alone
    assert "episode 2" not in out
    assert "teleop-sim attempts: attempt 4: success" in out
    assert "5/" not in out  # an unknown total shows the count alone
    assert set(display.tasks) == {("discretize", "episodes"), ("teleop-sim", "attempts")}
    assert display.events == 5


def test_messages_update_one_status_line_and_are_logged_on_request() -> None:
    console, buf = _console()
    with ProgressDisplay(console=console, transient=False) as display:
        say(display, "refine", "takeover: training (iteration 0)")
        say(display, "refine", "takeover: evaluating (iteration 0)")
    assert display.tasks == {}  # no bars for messages
    out = buf.getvalue()  # one status line, showing the latest message only
    assert "refine: takeover: evaluating (iteration 0)" in out
    assert "takeover: training" not in out
    console, buf = _console()
    with ProgressDisplay(console=console, log_messages=True) as display:
        say(display, "sweep", "cell 1/4 done: sigma=0.5")
        say(display, "sweep", "cell 2/4 done: sigma=1.5")
    lines = [ln for ln in buf.getvalue().splitlines() if ln.startswith("sweep: ")]
    assert lines == ["sweep: cell 1/4 done: sigma=0.5", "sweep: cell 2/4 done: sigma=1.5"]


def test_full_bars_go_when_the_next_starts_unless_kept() -> None:
    console, _ = _console()
    with ProgressDisplay(console=console) as display:
        Tally(display, "train", "trials", total=1).advance()
        Tally(display, "evaluate", "episodes", total=2).advance()  # train is full: dropped
        Tally(display, "merge", "episodes", total=1)  # evaluate is not full: kept
    assert list(display.tasks) == [("evaluate", "episodes"), ("merge", "episodes")]
    console, _ = _console()
    with ProgressDisplay(console=console, transient=False) as display:
        Tally(display, "hub", "files", total=1).advance()
        Tally(display, "hub", "revisions", total=1)
    assert list(display.tasks) == [("hub", "files"), ("hub", "revisions")]
