import numpy as np
import pytest

from dockrl.errors import ReportError
from dockrl.evaluation.plots.refine import ArmPoint, failure_starts, success_vs_iteration


def test_success_plot_has_one_line_per_arm_and_the_title():
    arms = {
        "targeted": [ArmPoint(0, 0.4, 0.2, 0.6), ArmPoint(1, 0.8, 0.6, 0.9)],
        "control": [ArmPoint(0, 0.4, 0.2, 0.6), ArmPoint(1, 0.5, 0.3, 0.7)],
    }
    fig = success_vs_iteration(arms, title="data org/x@abc policy p", target=0.9)
    ax = fig.axes[0]
    assert ax.get_title() == "data org/x@abc policy p"
    labels = ax.get_legend_handles_labels()[1]
    assert sorted(labels) == ["control", "target 0.9", "targeted"]
    ys = sorted(tuple(c.lines[0].get_ydata().tolist()) for c in ax.containers)
    assert ys == [(0.4, 0.5), (0.4, 0.8)]


def test_failure_plot_groups_by_outcome_and_marks_requests():
    starts = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]])
    fig = failure_starts(
        starts,
        ["success", "aborted", "aborted"],
        names=["x", "y"],
        bounds=((0, 0), (1, 1)),
        cells=(2, 2),
        requested=np.array([[0.31, 0.41]]),
        title="eval of p on rev abc",
    )
    ax = fig.axes[0]
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["success", "aborted", "requested demo"]
    aborted = ax.collections[1].get_offsets()
    assert np.allclose(aborted, starts[1:])
    assert ax.get_xlim() == (0.0, 1.0)


def test_plot_inputs_are_checked():
    with pytest.raises(ReportError, match="success plot: arms: need at least one"):
        success_vs_iteration({"targeted": []}, title="t")
    with pytest.raises(ReportError, match=r"failure plot: starts: need \(n, >=2\)"):
        failure_starts(np.zeros((3, 2)), ["success"], names=["x", "y"], title="t")


def test_long_titles_wrap_inside_the_figure() -> None:
    import matplotlib.pyplot as plt

    desc = (
        "targeted: demo/dock-forward@e6253951c716 / arms/targeted/iteration-1/policy; "
        "control: demo/dock-forward@0123456789ab / arms/control/iteration-1/policy"
    )
    figs = [
        success_vs_iteration(
            {"targeted": [ArmPoint(0, 0.5, 0.3, 0.7)], "control": [ArmPoint(0, 0.4, 0.2, 0.6)]},
            title=f"success vs iteration (from demo/dock-forward@e6253951c716)\n{desc}",
            target=0.9,
        ),
        failure_starts(
            np.array([[0.3, 0.1], [0.4, -0.1]]),
            ["success", "aborted"],
            names=["distance", "direction"],
            title=f"targeted iteration 1 starts\n{desc}",
        ),
    ]
    for fig in figs:
        fig.canvas.draw()
        box = fig.axes[0].title.get_window_extent()
        assert box.x0 >= 0 and box.x1 <= fig.bbox.width, (box, fig.bbox)
        assert box.y1 <= fig.bbox.height
        plt.close(fig)
