"""Automatic phase separation from velocity / acceleration (seed 000 sec. 3.1) and its agreement."""

from __future__ import annotations

import pytest
import torch

from lfd_torch.align.segmentation import (
    label_switch_indices,
    motion_features,
    relabel_phases,
    segment_demonstrations,
    segment_two_phases,
    segmentation_agreement,
)
from lfd_torch.data import DemonstrationSet


def test_step_change_is_found_exactly() -> None:
    """Fast constant-speed motion followed by a slow one: the change point is at the speed change."""
    t = torch.arange(300, dtype=torch.float64) / 100
    v = torch.where(torch.arange(300) < 180, 0.2, 0.005).to(torch.float64)
    x = torch.cumsum(v, 0) / 100
    pos = torch.stack([x, torch.zeros_like(x), torch.zeros_like(x)], -1)
    res = segment_two_phases(pos, t, features=["speed"], smooth_s=0.0)
    assert abs(res.switch_index - 180) <= 2
    assert res.labels.shape == (300,) and int(res.labels[:170].sum()) == 0 and bool(res.labels[190:].all())
    assert res.features.shape == (300, 2)


def test_agreement_numbers_by_hand(synthetic_demos: DemonstrationSet) -> None:
    ref = label_switch_indices(synthetic_demos)
    same = segmentation_agreement(synthetic_demos, ref)
    assert float(same.switch_time_error.max()) == 0.0 and same.mean_step_accuracy == 1.0
    shifted = segmentation_agreement(synthetic_demos, [s - 10 for s in ref])
    dt = 1.0 / synthetic_demos.fps
    assert torch.allclose(
        shifted.signed_switch_time_error, torch.full((len(ref),), -10 * dt, dtype=torch.float64)
    )
    lengths = torch.tensor([len(d) for d in synthetic_demos], dtype=torch.float64)
    assert torch.allclose(shifted.step_accuracy, 1 - 10 / lengths)
    s = shifted.summary()
    assert s["n"] == len(ref) and s["switch_time_bias_s"] == pytest.approx(-10 * dt)


def test_synthetic_demos_agree(synthetic_demos: DemonstrationSet) -> None:
    auto = segment_demonstrations(synthetic_demos)
    agr = segmentation_agreement(synthetic_demos, auto)
    assert agr.mean_step_accuracy > 0.85


def test_simulated_demos_agreement(pcb_demos: DemonstrationSet) -> None:
    """Measured on the 9 simulated PCB demos (seed 0): mean switch error ~0.7 s, step accuracy ~0.89.
    The teacher's slow re-alignments before the labelled switch look like assembling motion."""
    auto = segment_demonstrations(pcb_demos)
    agr = segmentation_agreement(pcb_demos, auto)
    assert agr.mean_step_accuracy > 0.8
    assert agr.mean_switch_time_error < 1.2


def test_relabel_sets_labels_and_switch_pose(pcb_demos: DemonstrationSet) -> None:
    idx = [len(d) // 2 for d in pcb_demos]
    out = relabel_phases(pcb_demos, idx)
    assert label_switch_indices(out) == idx
    d0 = out[0]
    assert d0.switch_pose is not None and d0.ee_position is not None
    assert torch.equal(d0.switch_pose.position, d0.ee_position[idx[0]])
    with pytest.raises(ValueError, match="outside"):
        relabel_phases(pcb_demos, [0] * len(pcb_demos))


def test_errors() -> None:
    with pytest.raises(ValueError, match="strictly increasing"):
        motion_features(torch.zeros(5, 3), torch.zeros(5))
    with pytest.raises(ValueError, match="features"):
        segment_two_phases(torch.rand(20, 3), torch.arange(20.0), features=["jerk"])
