r"""Point-by-point execution of a plan (seed 000 sec. 3.2), shared by every LfD policy.

:class:`PointTracker` is the bare state machine: the ``n``-th reference is commanded until the position
error ``||p_hat_n - p||`` is under ``threshold`` (0.2 mm in the paper) -- then the next point, and any
later points already within the threshold, become current -- or until the point has been commanded for
``timeout_s`` (then exactly one point is advanced, so a blocked contact cannot deadlock the tracker).
The plan is done when its last point is reached or times out.

:class:`TrackingPolicy` is the :class:`~lfd_torch.policies.base.Policy` base that executes a
:class:`~lfd_torch.policies.base.Plan` with it: per-phase stiffness (``Command.k_pos`` and
``Command.gains`` by the seed 000 rule, :func:`lfd_torch.impedance.seed000_gains`), orientation from
the plan or re-queried online from the measured position (eq. 7), and, while the wrench policy is active, the
feed-forward wrench and the safety band (eq. 8; :func:`lfd_torch.policies.wrench.wrench_band`), with
``stop_reason="wrench_band"`` when the band is left. Query cost: one 1-point GMR per command for the
wrench (when active) and for online orientation (when enabled), throttled by the configs' periods.

Command path cost: everything that does not depend on the measurement is computed once -- the wrench
GMM's per-component Cholesky factors of the input block, log-determinants, regression gains and
conditional covariances once per fit (:class:`lfd_torch.mixtures.gmr.Conditioner` and its numpy copy
:class:`lfd_torch.mixtures.gmr_np.PointConditioner`), and per plan (:meth:`TrackingPolicy.start`) the
float64 plan rows, each point's phase, stiffness, gains and band activity, and the goal's rotation
terms. The per-command path is numpy float64 (the 1 kHz loop's array library; torch is for the
models): the env observation's arrays go straight in (:meth:`Policy.act`, no tensors), the tracker's
and the contact check's distances are ``sqrt(dot(e, e))`` (torch's float64 norm bit for bit, tested),
the wrench GMR is :meth:`WrenchModel.predict_point_np` and the band
:func:`~lfd_torch.policies.wrench.wrench_band_np`. Tracker indices, targets, gains and band decisions
equal the uncached torch computation's; the feed-forward wrench and the band ratio agree with it to
1e-12 relative (they differ from torch's in the last bits: another summation order), which leaves the
episode records unchanged (``tests/policies/test_command_cache.py``, the golden records test,
``benchmarks/bench_policy_loop.py``'s record check).
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from lfd_torch.data import Pose
from lfd_torch.eval.method import Observation
from lfd_torch.impedance import seed000_gains
from lfd_torch.policies.adapters import gain_phase, impedance_arrays, pose_action
from lfd_torch.policies.base import Command, ImpedanceObservation, Plan, Policy
from lfd_torch.policies.config import PolicyCommonConfig, TrackingConfig, WrenchBandConfig
from lfd_torch.policies.wrench import WrenchModel, wrench_band_np

__all__ = ["PointTracker", "TrackingPolicy", "seed000_gains"]


@dataclass
class PointTracker:
    """Advance / timeout logic over ``positions (T, 3)`` (module docstring).

    :ivar index: the current point.  :ivar since: time the current point became current [s].
    :ivar done: the last point was reached or timed out.
    :ivar n_timeouts: points advanced by timeout so far.
    """

    positions: Tensor
    threshold: float = 2e-4
    timeout_s: float = 0.1
    index: int = 0
    since: float | None = None
    done: bool = False
    n_timeouts: int = 0

    def __post_init__(self) -> None:
        if self.positions.ndim != 2 or self.positions.shape[-1] != 3 or self.positions.shape[0] < 1:
            raise ValueError(f"positions must be (T >= 1, 3), got {tuple(self.positions.shape)}")
        if not self.threshold > 0 or not self.timeout_s > 0:
            raise ValueError("threshold and timeout_s must be > 0")
        self.positions = self.positions.to(torch.float64)
        # the distances in numpy: sqrt(dot(e, e)) is torch's float64 norm bit for bit (tested), at a
        # fraction of the per-call cost of tensor indexing and a torch reduction
        self._points = self.positions.detach().cpu().numpy()

    def update(self, time: float, position: Tensor | np.ndarray) -> int:
        """Advance for the measured ``position (3,)`` at ``time`` [s]; returns the current index."""
        if self.since is None:
            self.since = float(time)
        if self.done:
            return self.index
        p = position.detach().cpu().numpy() if isinstance(position, Tensor) else np.asarray(position)
        p = p.astype(np.float64, copy=False).reshape(3)
        points = self._points
        last = points.shape[0] - 1
        while True:
            e = points[self.index] - p
            err = math.sqrt(float(np.dot(e, e)))
            reached = err < self.threshold
            timed_out = (float(time) - self.since) >= self.timeout_s
            if not (reached or timed_out):
                break
            if timed_out and not reached:
                self.n_timeouts += 1
            if self.index == last:
                self.done = True
                break
            self.index += 1
            self.since = float(time)
            if not reached:
                break
        return self.index


class TrackingPolicy(Policy):
    """Executes a plan point by point (module docstring); subclasses implement ``fit`` / ``plan``.

    Subclasses set ``tracking``, ``band``, ``orientation_mode``, ``requery_period_s``, ``wrench_model``
    and implement :meth:`_k_pos` and :meth:`_online_orientation`; plans carry ``extras["goal_pose"]``.
    """

    tracking: TrackingConfig
    band: WrenchBandConfig
    orientation_mode: str = "plan"
    requery_period_s: float = 0.0
    wrench_model: WrenchModel | None = None
    #: phase names during which the band is active when ``band.start == "phase"``
    band_phases: tuple[str, ...] = ("assembling",)

    def _init_execution(self, config: PolicyCommonConfig) -> None:
        """Execution settings from the config's shared fields; no models fitted yet."""
        self.tracking = config.tracking
        self.band = config.band
        self.orientation_mode = config.orientation_mode
        self.requery_period_s = config.requery_period_s
        self.wrench_model = None
        self.fit_info: dict[str, Any] = {}

    @abstractmethod
    def _k_pos(self, phase_name: str) -> float:
        """Translational stiffness [N/m] for a phase."""

    @abstractmethod
    def _online_orientation(self, plan: Plan, index: int, position: Tensor) -> Tensor:
        """Orientation (4,) re-queried from the measured ``position`` (3,) at plan point ``index``."""

    # ------------------------------------------------------------------ execution
    def start(self, plan: Plan) -> None:
        if plan.positions.ndim != 2 or plan.positions.shape[0] < 1:
            raise ValueError("start needs a plan with at least one point")
        if self.orientation_mode not in ("plan", "online"):
            raise ValueError(f"orientation_mode must be 'plan' or 'online', got {self.orientation_mode!r}")
        if self.band.start not in ("phase", "contact"):
            raise ValueError(f"band.start must be 'phase' or 'contact', got {self.band.start!r}")
        self._plan = plan
        self._tracker = PointTracker(plan.positions, self.tracking.threshold, self.tracking.timeout_s)
        self._stopped: str | None = None
        self._stop_position: Tensor | None = None
        self._stop_quaternion: Tensor | None = None
        self._contact = False
        self._violations = 0
        self._q_online: Tensor | None = None
        self._q_time = -math.inf
        self._w_cache: tuple[np.ndarray, np.ndarray, np.ndarray, Tensor] | None = None
        self._w_time = -math.inf
        self._goal: Pose | None = plan.extras.get("goal_pose")
        self.last_band: dict[str, float] = {}
        # per-plan constants of the command path (computed once here, not at every command):
        # float64 rows of the plan, the phase name / stiffness / gains of every point, the goal's
        # rotation terms for the wrench GMR (numpy), and the feed-forward zeros
        self._plan_positions = plan.positions.to(torch.float64).unbind(0)
        self._plan_quaternions = plan.quaternions.to(torch.float64).unbind(0)
        names = plan.phase_names
        self._point_phase = [names[int(i)] for i in plan.phase.tolist()]
        self._phase_k = {name: self._k_pos(name) for name in set(self._point_phase)}
        self._phase_gains = {n: seed000_gains(k, self.tracking.d_pos) for n, k in self._phase_k.items()}
        self._goal_terms = (
            None
            if self.wrench_model is None or self._goal is None
            else self.wrench_model.goal_terms_np(self._goal)
        )
        self._band_phase = [name in self.band_phases for name in self._point_phase]
        self._zeros6 = torch.zeros(6, dtype=torch.float64)
        # the pose actions: the gain phase of each phase's gains (checked here, once per plan, by
        # command_to_action's check), the plan rows in numpy, each point's action made on first use
        self._phase_action = {n: gain_phase(k, self._phase_gains[n]) for n, k in self._phase_k.items()}
        self._positions_np = plan.positions.detach().to("cpu", torch.float64).numpy()
        self._quaternions_np = plan.quaternions.detach().to("cpu", torch.float64).numpy()
        self._action_rows: list[np.ndarray | None] = [None] * int(plan.positions.shape[0])

    @property
    def tracker(self) -> PointTracker:
        if not hasattr(self, "_tracker"):
            raise RuntimeError("call start(plan) before command()")
        return self._tracker

    def _wrench_query(
        self, time: float, position: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, Tensor]:
        """Wrench GMR at the measured position in numpy (cached factorisations and goal terms: one
        1-point query is the per-command cost), re-queried at most every ``band.query_period_s``:
        ``(w_hat (6,), Sigma_hat (6, 6), feed-forward (6,) array and the same as a tensor)``."""
        assert self.wrench_model is not None and self._goal_terms is not None
        if self._w_cache is None or time - self._w_time >= self.band.query_period_s:
            mean, cov = self.wrench_model.predict_point_np(position, self._goal_terms, self.band.covariance)
            ff = self.band.ff_scale * mean if self.band.feedforward else np.zeros(6)
            self._w_cache = (mean, cov, ff, torch.from_numpy(ff))
            self._w_time = time
        return self._w_cache

    def command(self, observation: ImpedanceObservation) -> Command:
        return self._command(
            float(observation.time),
            _f64(observation.ee_position, 3),
            _f64(observation.ee_quaternion, 4),
            _f64(observation.wrench, 6),
        )[0]

    def _command_and_action(self, observation: Observation) -> tuple[Command, np.ndarray]:
        """The env observation's arrays straight into the numpy command path (no tensors)."""
        return self._command(*impedance_arrays(observation))

    def _plan_action(self, i: int, name: str) -> np.ndarray:
        """The pose action of plan point ``i`` with zero feed-forward (made on first use, per plan)."""
        row = self._action_rows[i]
        if row is None:
            row = pose_action(self._positions_np[i], self._quaternions_np[i], None, self._phase_action[name])
            self._action_rows[i] = row
        return row

    def _command(
        self, t: float, p: np.ndarray, q_meas: np.ndarray, w_meas: np.ndarray
    ) -> tuple[Command, np.ndarray]:
        """:meth:`command` on float64 numpy ``p (3,)``, ``q_meas (4,)``, ``w_meas (6,)`` at time ``t``,
        and its pose action (:func:`~lfd_torch.policies.adapters.command_to_action` of the command,
        bit for bit: the same :func:`~lfd_torch.policies.adapters.pose_action` of the same values)."""
        tr = self.tracker
        if self._stopped is not None:
            assert self._stop_position is not None and self._stop_quaternion is not None
            i = tr.index
            name = self._point_phase[i]
            k = self._phase_k[name]
            cmd = Command(
                self._stop_position,
                self._stop_quaternion,
                k,
                self._zeros6,
                name,
                i,
                tr.done,
                self._stopped,
                dict(self._phase_gains[name]),
                dict(self.last_band),
            )
            p_stop, q_stop = self._stop_position.numpy(), self._stop_quaternion.numpy()
            return cmd, pose_action(p_stop, q_stop, None, self._phase_action[name])
        i = tr.update(t, p)
        name = self._point_phase[i]
        k = self._phase_k[name]
        online = self.orientation_mode == "online"
        if online:
            if self._q_online is None or t - self._q_time >= self.requery_period_s:
                self._q_online = self._online_orientation(self._plan, i, torch.from_numpy(p)).to(
                    torch.float64
                )
                self._q_time = t
            q = self._q_online
        else:
            q = self._plan_quaternions[i]
        if not self._contact:
            f = w_meas[:3]
            if math.sqrt(float(np.dot(f, f))) > self.band.contact_force:  # torch's norm bit for bit
                self._contact = True
        active = self._goal_terms is not None and (
            self._band_phase[i] if self.band.start == "phase" else self._contact
        )
        ff, ff_np = self._zeros6, None
        info: dict[str, float] = {"band_active": float(active), "n_timeouts": float(tr.n_timeouts)}
        stop: str | None = None
        if active:
            w_hat, w_cov, ff_np, ff = self._wrench_query(t, p)
            if self.band.enabled:
                b = self.band
                chk = wrench_band_np(w_meas, w_hat, w_cov, b.beta, b.force_noise, b.torque_noise, b.blocks)
                info["band_ratio"] = float(chk.ratio.max())
                if bool(chk.inside):
                    self._violations = 0
                else:
                    self._violations += 1
                    if self._violations >= max(1, self.band.patience):
                        stop = "wrench_band"
        self.last_band = info
        gains = dict(self._phase_gains[name])
        phase = self._phase_action[name]
        if stop is not None:
            self._stopped = stop
            self._stop_position = torch.from_numpy(p.copy())
            self._stop_quaternion = torch.from_numpy(q_meas.copy())
            cmd = Command(
                self._stop_position,
                self._stop_quaternion,
                k,
                self._zeros6,
                name,
                i,
                tr.done,
                stop,
                gains,
                info,
            )
            return cmd, pose_action(p, q_meas, None, phase)
        cmd = Command(self._plan_positions[i], q, k, ff, name, i, tr.done, None, gains, info)
        if online:
            q_np = q.detach().to("cpu", torch.float64).numpy()
            return cmd, pose_action(self._positions_np[i], q_np, ff_np, phase)
        action = self._plan_action(i, name).copy()
        if ff_np is not None:
            action[7:13] = ff_np
        return cmd, action


def _f64(x: Tensor | np.ndarray, n: int) -> np.ndarray:
    """``x`` as a float64 numpy array ``(n,)`` (a view where it already is one)."""
    if isinstance(x, Tensor):
        x = x.detach().to("cpu", torch.float64).numpy()
    return np.asarray(x, dtype=np.float64).reshape(n)
