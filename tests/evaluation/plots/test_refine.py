import numpy as np
import pytest

from dockrl.errors import ReportError
from dockrl.evaluation.plots.refine import (
    ArmPoint,
    failure_starts,
    pose_map,
    success_vs_demos,
    success_vs_iteration,
)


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
    with pytest.raises(ReportError, match="success plot: arms: need at least one"):
        success_vs_demos({"takeover": []}, title="t")
    with pytest.raises(ReportError, match="pose map: groups: need at least one pose"):
        pose_map({"a": np.zeros((0, 3))}, title="t")
    with pytest.raises(ReportError, match=r"pose map: a: need \(n, 2\) or \(n, 3\) poses"):
        pose_map({"a": np.zeros((2, 1))}, title="t")


def test_success_vs_demos_puts_the_arms_at_their_demonstration_counts():
    arms = {
        "takeover": [ArmPoint(0, 0.6, 0.5, 0.7, 0), ArmPoint(1, 0.9, 0.85, 0.95, 5)],
        "random": [ArmPoint(0, 0.6, 0.5, 0.7, 0), ArmPoint(1, 0.7, 0.6, 0.8, 5)],
    }
    ax = success_vs_demos(arms, title="t", target=0.9).axes[0]
    assert ax.get_xlabel() == "demonstrations added"
    xs = [np.round(c.lines[0].get_xdata(), 0).tolist() for c in ax.containers]
    assert xs == [[0.0, 5.0], [0.0, 5.0]]
    ys = sorted(tuple(c.lines[0].get_ydata().tolist()) for c in ax.containers)
    assert ys == [(0.6, 0.7), (0.6, 0.9)]


def test_pose_map_draws_arrows_in_centimetres_over_the_background():
    poses = np.array([[0.2, 0.1, np.pi], [0.3, -0.1, np.pi / 2]])
    ax = pose_map(
        {"after iteration 0": poses},
        title="t",
        landmarks=[(0.0, 0.035)],
        background=np.array([[0.4, 0.0, 3.1]]),
    ).axes[0]
    (quiver,) = [c for c in ax.collections if hasattr(c, "U")]
    assert np.allclose(quiver.get_offsets(), poses[:, :2] * 100)
    assert np.allclose(quiver.U, [-1.0, 0.0], atol=1e-9) and np.allclose(quiver.V, [0.0, 1.0])
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["evaluation starts", "after iteration 0"]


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
        success_vs_demos(
            {"takeover": [ArmPoint(0, 0.5, 0.3, 0.7)], "random": [ArmPoint(0, 0.4, 0.2, 0.6)]},
            title=f"success vs demonstrations added (from demo/dock-forward@e6253951c716)\n{desc}",
        ),
        pose_map({"after iteration 0": np.array([[0.3, 0.1, 3.0]])}, title=f"take-over\n{desc}"),
    ]
    for fig in figs:
        fig.canvas.draw()
        box = fig.axes[0].title.get_window_extent()
        assert box.x0 >= 0 and box.x1 <= fig.bbox.width, (box, fig.bbox)
        assert box.y1 <= fig.bbox.height
        plt.close(fig)
