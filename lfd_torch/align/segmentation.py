r"""Automatic separation of a demonstration into its approaching and assembling phases (seed 000 sec. 3.1).

Seed 000 separates its demonstrations by hand and notes that "automatic separation is also possible by
analyzing velocity and acceleration feature of it". The approaching phase is fast and coarse (low data
density, large accelerations), the assembling phase slow and careful (sec. 1: "density of the data after
the specific pose is relatively high"). We implement that as a *single change point* in per-step
velocity / acceleration features:

1. Velocity ``v_n`` by central differences of the (optionally smoothed) positions, ``a_n`` likewise of
   ``v_n``; moving-average smoothing over ``smooth_s`` seconds before each difference.
2. Features ``f_n = [log(|v_n| + eps_v), log(|a_n| + eps_a)]`` (log: speeds span two decades; the
   epsilons stop sensor-still samples from dominating).
3. The switch ``s`` maximises the two-segment Gaussian log-likelihood of the features (each segment
   with its own mean and diagonal variance): ``s = argmin_s  s sum_d log var_d[0:s] + (T - s) sum_d
   log var_d[s:T]`` over ``s`` in ``[min_fraction T, (1 - min_fraction) T]``, computed for all ``s`` at
   once from cumulative sums. Ties and the direction are fixed by requiring the first segment to be the
   faster one (mean log-speed); if the best split violates that, the best admissible one is used.
   Leading and trailing samples at rest (``|v| < still_speed``) are excluded from the search.

``s`` is the index of the first assembling step (labels ``0`` before, ``1`` from ``s`` on), the same
convention as the demonstrator's labels (its ``switch_pose`` is the measured pose at that index).

Agreement with labels (:func:`segmentation_agreement`): the switch-time error ``|t[s_auto] -
t[s_label]|`` [s] and the per-step label accuracy, per demonstration and aggregated.

Known bias (measured on the simulated PCB demonstrations, see the policies' report): a human teacher's
slow *re-alignments* around the pre-assembly pose look like assembling motion in velocity /
acceleration, so the automatic switch tends to come earlier than the teacher's label.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from lfd_torch.data import Demonstration, DemonstrationSet, Pose
from lfd_torch.geometry._checks import ArrayLike, as_tensor, check_finite

__all__ = [
    "SegmentationAgreement",
    "SegmentationResult",
    "label_switch_indices",
    "motion_features",
    "relabel_phases",
    "segment_demonstrations",
    "segment_two_phases",
    "segmentation_agreement",
]


@dataclass
class SegmentationResult:
    """Outcome of :func:`segment_two_phases` for one trajectory.

    :ivar switch_index: index of the first assembling step.
    :ivar labels: ``(T,)`` int64, 0 = approaching, 1 = assembling.
    :ivar cost: ``(T,)`` segmentation cost per candidate switch (``inf`` outside the admissible range).
    :ivar features: ``(T, 2)`` the ``[log speed, log acceleration]`` features.
    """

    switch_index: int
    labels: torch.Tensor
    cost: torch.Tensor
    features: torch.Tensor


@dataclass
class SegmentationAgreement:
    """Agreement of automatic switches with reference labels over ``M`` demonstrations.

    :ivar switch_time_error: ``(M,)`` ``|t_auto - t_label|`` [s].
    :ivar signed_switch_time_error: ``(M,)`` ``t_auto - t_label`` [s] (negative = too early).
    :ivar step_accuracy: ``(M,)`` fraction of steps with the same label.
    """

    switch_time_error: torch.Tensor
    signed_switch_time_error: torch.Tensor
    step_accuracy: torch.Tensor

    @property
    def mean_switch_time_error(self) -> float:
        return float(self.switch_time_error.mean())

    @property
    def median_switch_time_error(self) -> float:
        return float(self.switch_time_error.median())

    @property
    def mean_step_accuracy(self) -> float:
        return float(self.step_accuracy.mean())

    def summary(self) -> dict[str, float]:
        """Plain numbers for result files: mean / median / max switch-time error, mean accuracy, M."""
        return {
            "n": float(self.switch_time_error.numel()),
            "switch_time_error_mean_s": self.mean_switch_time_error,
            "switch_time_error_median_s": self.median_switch_time_error,
            "switch_time_error_max_s": float(self.switch_time_error.max()),
            "switch_time_bias_s": float(self.signed_switch_time_error.mean()),
            "step_accuracy_mean": self.mean_step_accuracy,
            "step_accuracy_min": float(self.step_accuracy.min()),
        }


def _moving_average(x: torch.Tensor, width: int) -> torch.Tensor:
    """Centred moving average along dim 0 with edge replication; ``(T, D) -> (T, D)``."""
    if width <= 1:
        return x
    pad_l = (width - 1) // 2
    pad_r = width - 1 - pad_l
    xp = torch.cat([x[:1].expand(pad_l, -1), x, x[-1:].expand(pad_r, -1)], dim=0)
    c = torch.cumsum(torch.cat([xp.new_zeros(1, x.shape[1]), xp], dim=0), dim=0)
    return (c[width:] - c[:-width]) / width


def motion_features(
    positions: ArrayLike,
    times: ArrayLike,
    *,
    smooth_s: float = 0.05,
    eps_v: float = 1e-3,
    eps_a: float = 1e-2,
) -> torch.Tensor:
    """``[log(|v| + eps_v), log(|a| + eps_a)]`` per step.

    :param positions: ``(T, 3)`` [m].  :param times: ``(T,)`` [s], strictly increasing.
    :param smooth_s: moving-average window [s] applied to positions and to velocities (0 = none).
    :param eps_v: speed floor [m/s].  :param eps_a: acceleration floor [m/s^2].
    :return: ``(T, 2)`` float64.
    """
    p = as_tensor(positions, "positions").to(torch.float64)
    t = as_tensor(times, "times").to(torch.float64).reshape(-1)
    if p.ndim != 2 or p.shape[0] != t.shape[0] or p.shape[0] < 3:
        raise ValueError(
            f"positions (T, 3) and times (T,) with T >= 3 expected, got {tuple(p.shape)}, {tuple(t.shape)}"
        )
    check_finite(p, "positions")
    check_finite(t, "times")
    if bool((t.diff() <= 0).any()):
        raise ValueError("times must be strictly increasing")
    dt = float(t.diff().mean())
    width = max(1, int(round(smooth_s / dt))) if smooth_s > 0 else 1
    ps = _moving_average(p, width)
    v = torch.gradient(ps, spacing=(t,), dim=0)[0]
    vs = _moving_average(v, width)
    a = torch.gradient(vs, spacing=(t,), dim=0)[0]
    return torch.stack([torch.log(v.norm(dim=-1) + eps_v), torch.log(a.norm(dim=-1) + eps_a)], dim=-1)


def segment_two_phases(
    positions: ArrayLike,
    times: ArrayLike,
    *,
    smooth_s: float = 0.05,
    eps_v: float = 1e-3,
    eps_a: float = 1e-2,
    min_fraction: float = 0.1,
    features: Sequence[str] = ("speed", "acceleration"),
    still_speed: float = 2e-3,
) -> SegmentationResult:
    """Single change point between a fast approaching and a slow assembling phase (module docstring).

    :param positions: ``(T, 3)``; :param times: ``(T,)`` [s].
    :param min_fraction: each phase has at least this fraction of the (moving) steps.
    :param still_speed: leading / trailing samples slower than this [m/s] (the robot at rest before the
        motion, a final press or dwell) are left out of the change-point search; a trailing rest
        belongs to the assembling phase.
    :param features: which features to use, a subset of ``("speed", "acceleration")``.
    :return: :class:`SegmentationResult`.
    """
    f_all = motion_features(positions, times, smooth_s=smooth_s, eps_v=eps_v, eps_a=eps_a)
    cols = {"speed": 0, "acceleration": 1}
    unknown = set(features) - set(cols)
    if unknown or not features:
        raise ValueError(f"features must be a non-empty subset of {tuple(cols)}, got {tuple(features)}")
    if not 0.0 < min_fraction < 0.5:
        raise ValueError(f"min_fraction must lie in (0, 0.5), got {min_fraction}")
    T = f_all.shape[0]
    # leading / trailing still samples (before the motion starts, a final press or dwell) are not
    # evidence for either moving phase: segment the moving part only
    speed = f_all[:, 0].exp() - eps_v
    moving = torch.nonzero(speed > still_speed).flatten()
    a, b = (int(moving[0]), int(moving[-1]) + 1) if moving.numel() >= 4 else (0, T)
    f = f_all[a:b, [cols[k] for k in features]]
    n = f.shape[0]
    z = f.new_zeros(1, f.shape[1])
    c1 = torch.cat([z, torch.cumsum(f, 0)])  # (n+1, d): sums of the first s samples
    c2 = torch.cat([z, torch.cumsum(f * f, 0)])
    s = torch.arange(n + 1, dtype=f.dtype)
    n1, n2 = s[:, None], (n - s)[:, None]
    var_floor = 1e-6
    mean1 = c1 / n1.clamp_min(1)
    mean2 = (c1[-1] - c1) / n2.clamp_min(1)
    var1 = (c2 / n1.clamp_min(1) - mean1.square()).clamp_min(var_floor)
    var2 = ((c2[-1] - c2) / n2.clamp_min(1) - mean2.square()).clamp_min(var_floor)
    cost_local = n1[:, 0] * var1.log().sum(-1) + n2[:, 0] * var2.log().sum(-1)
    lo = max(1, int(round(min_fraction * n)))
    hi = min(n - 1, n - lo)
    admissible = torch.zeros(n + 1, dtype=torch.bool)
    admissible[lo : hi + 1] = True
    v_col = list(features).index("speed") if "speed" in features else 0
    faster_first = mean1[:, v_col] > mean2[:, v_col]
    ok = admissible & faster_first
    if not bool(ok.any()):
        ok = admissible
    cost_local = torch.where(ok, cost_local, torch.full_like(cost_local, float("inf")))
    cost = torch.full((T,), float("inf"), dtype=f.dtype)
    cost[a : a + n] = cost_local[:n]
    switch = a + int(cost_local.argmin())
    labels = (torch.arange(T) >= switch).to(torch.int64)
    return SegmentationResult(switch, labels, cost[:T], f_all)


def _require_motion(d: Demonstration, i: int) -> torch.Tensor:
    if d.ee_position is None:
        raise ValueError(f"demonstration {i} has no ee_position: automatic segmentation needs positions")
    return d.ee_position


def segment_demonstrations(
    demos: DemonstrationSet | Sequence[Demonstration], **kwargs: float | Sequence[str]
) -> list[int]:
    """:func:`segment_two_phases` on every demonstration's ``ee_position``; returns the switch indices."""
    out = []
    for i, d in enumerate(demos):
        res = segment_two_phases(_require_motion(d, i), d.timestamps, **kwargs)  # type: ignore[arg-type]
        out.append(res.switch_index)
    return out


def label_switch_indices(demos: DemonstrationSet | Sequence[Demonstration]) -> list[int]:
    """Index of the first non-zero phase label of every demonstration (its labelled switch)."""
    out = []
    for i, d in enumerate(demos):
        if d.phase is None:
            raise ValueError(f"demonstration {i} has no phase labels")
        nz = torch.nonzero(d.phase > 0).flatten()
        out.append(int(nz[0]) if nz.numel() else len(d))
    return out


def segmentation_agreement(
    demos: DemonstrationSet | Sequence[Demonstration], switch_indices: Sequence[int]
) -> SegmentationAgreement:
    """Compare automatic switch indices with the demonstrations' phase labels (module docstring).

    :param switch_indices: one index per demonstration (first assembling step).
    """
    demos = list(demos)
    if len(switch_indices) != len(demos):
        raise ValueError(f"got {len(switch_indices)} switch indices for {len(demos)} demonstrations")
    ref = label_switch_indices(demos)
    err, acc = [], []
    for d, s_auto, s_ref in zip(demos, switch_indices, ref, strict=True):
        t = d.timestamps.to(torch.float64)
        n = len(d)
        ta = float(t[min(int(s_auto), n - 1)])
        tr = float(t[min(int(s_ref), n - 1)])
        err.append(ta - tr)
        auto = (torch.arange(n) >= int(s_auto)).to(torch.int64)
        assert d.phase is not None
        acc.append(float((auto == (d.phase > 0).to(torch.int64)).to(torch.float64).mean()))
    e = torch.tensor(err, dtype=torch.float64)
    return SegmentationAgreement(e.abs(), e, torch.tensor(acc, dtype=torch.float64))


def relabel_phases(
    demos: DemonstrationSet, switch_indices: Sequence[int], phase_names: tuple[str, str] | None = None
) -> DemonstrationSet:
    """A copy of ``demos`` with two-phase labels at ``switch_indices`` and ``switch_pose`` re-measured there.

    :param phase_names: default the set's own names, else ``("approaching", "assembling")``.
    """
    if len(switch_indices) != len(demos):
        raise ValueError(f"got {len(switch_indices)} switch indices for {len(demos)} demonstrations")
    out = []
    for i, (d, s) in enumerate(zip(demos, switch_indices, strict=True)):
        n = len(d)
        if not 0 < int(s) < n:
            raise ValueError(f"switch index {s} of demonstration {i} outside (0, {n})")
        names = phase_names or d.phase_names or ("approaching", "assembling")
        labels = (torch.arange(n) >= int(s)).to(torch.int64)
        changes: dict[str, object] = {"phase": labels, "phase_names": tuple(names)}
        if d.ee_position is not None and d.ee_quaternion is not None:
            changes["switch_pose"] = Pose(d.ee_position[int(s)].clone(), d.ee_quaternion[int(s)].clone())
        out.append(d.replace(**changes))
    return DemonstrationSet(out, fps=demos.fps, robot_type=demos.robot_type)
