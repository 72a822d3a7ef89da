"""lfd_torch.eval.plots: equal axis scaling and the fixture outlines in the seed 000 figures (Figs. 8-13)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from lfd_torch.eval import plots


@pytest.fixture
def captured(monkeypatch):
    """The figures the plot functions save (the real save_figure still writes them)."""
    figs = []
    real = plots.save_figure

    def spy(fig, path, title="", **kw):
        figs.append(fig)
        return real(fig, path, title, **kw)

    monkeypatch.setattr(plots, "save_figure", spy)
    return figs


def _black(ax) -> list:
    from matplotlib.colors import same_color

    return [ln for ln in ax.get_lines() if same_color(ln.get_color(), "k")]


def _spans(ax) -> np.ndarray:
    return np.array([np.diff(ax.get_xlim())[0], np.diff(ax.get_ylim())[0], np.diff(ax.get_zlim())[0]])


def test_ellipsoid_panels_use_equal_axis_scaling(tmp_path: Path, captured) -> None:
    # a stretched view: 0.1 m along x, 2 mm along y, 1 cm along z (the assembling phase's shape)
    t = np.linspace(0.0, 1.0, 30)
    demo = np.c_[0.1 * t, 0.002 * np.sin(6 * t), 0.01 * t]
    view = plots.ComponentView(
        "assembly / goal frame (K=2)",
        np.array([[0.02, 0.0, 0.002], [0.08, 0.001, 0.008]]),
        np.array([np.diag([1e-4, 1e-7, 1e-6])] * 2),
        [demo, demo + 0.0005],
    )
    plots.plot_ellipsoids([view], tmp_path / "g.png")
    (fig,) = captured
    (ax,) = fig.axes
    spans = _spans(ax)
    assert np.allclose(spans, spans[0], rtol=1e-9), spans
    assert np.allclose(ax.get_box_aspect(), ax.get_box_aspect()[0])
    assert (tmp_path / "g.png").stat().st_size > 0


def test_ellipsoid_panels_draw_the_outlines_of_their_view(tmp_path: Path, captured) -> None:
    view = plots.ComponentView("v", np.zeros((1, 3)), np.eye(3)[None] * 1e-6, [np.zeros((2, 3))])
    pins = np.array([[-0.01, 0.0, 0.0], [-0.01, 0.0, 0.003], [0.0, 0.0, 0.003]])
    plots.plot_ellipsoids([view, view], tmp_path / "g.png", outlines=[[("pins", pins)], []])
    fig = captured[0]
    black = [_black(ax) for ax in fig.axes]
    assert [len(b) for b in black] == [1, 0]
    with pytest.raises(ValueError, match="one list per view"):
        plots.plot_ellipsoids([view, view], tmp_path / "h.png", outlines=[[]])


def test_trajectory_panels_use_equal_scaling_and_draw_the_outlines_in_both(tmp_path: Path, captured) -> None:
    t = np.linspace(0.0, 1.0, 50)[:, None]
    demo = np.array([0.3, -0.1, 0.2]) * (1 - t) + np.array([0.48, 0.0, 0.03]) * t
    outlines = [
        ("pins", np.array([[0.466, 0.029], [0.468, 0.029], [0.468, 0.026]])),
        ("lip", np.eye(2) * 0.03),
    ]
    plots.plot_trajectories(
        [demo], [demo + 0.001], tmp_path / "t.png", executed=[demo], goal=demo[-1], outlines=outlines
    )
    (fig,) = captured
    ax3, ax2 = fig.axes
    spans = _spans(ax3)
    assert np.allclose(spans, spans[0], rtol=1e-9), spans
    assert ax2.get_aspect() == 1.0
    for ax in (ax3, ax2):  # both panels draw every outline, in black
        assert len(_black(ax)) == len(outlines)
    # in the 3-D panel, in the plane through the goal
    y3 = [ln.get_data_3d()[1] for ln in _black(ax3)]
    assert all(np.allclose(y, demo[-1, 1]) for y in y3)


def test_orientation_in_frame_is_sign_invariant_and_reads_identity_in_its_frame() -> None:
    from lfd_torch.geometry.quat_np import axis_angle_to_quat, quat_mul

    frame = axis_angle_to_quat(np.array([1.0, 0.0, 0.0]), np.pi)  # the tool pointing down
    small = axis_angle_to_quat(np.array([[0.0, 0.0, 1.0]] * 5), np.linspace(0.0, 0.3, 5))
    q = quat_mul(frame, small)
    q[1::2] *= -1.0  # the same orientations on the other hemisphere, every other sample
    rel = plots.orientation_in_frame(q, frame)
    assert np.allclose(rel, small, atol=1e-12)
    assert np.allclose(plots.orientation_in_frame(frame[None], frame), [[1.0, 0.0, 0.0, 0.0]])


def test_outlines_in_frame_agrees_with_pose_to_local() -> None:
    from lfd_torch.data import Pose
    from lfd_torch.geometry.quat_np import axis_angle_to_quat

    q = axis_angle_to_quat(np.array([0.3, -1.0, 0.5]), 2.2)
    p = np.array([0.48, 0.01, 0.03])
    line = np.random.default_rng(0).normal(size=(7, 3)) * 0.01 + p
    ((label, local),) = plots.outlines_in_frame([("walls", line)], p, q)
    pose = Pose(torch.as_tensor(p), torch.as_tensor(q))
    assert label == "walls"
    assert np.allclose(local, pose.to_local(torch.as_tensor(line)).numpy(), atol=1e-14)
