r"""Correction-augmented TP-GMM policy: seed 001's Algorithm 1 in the target frame (sec. III-B's last
paragraph, "transferring the coordinate to relative coordinate and extend the GMM to task-parametric
Gaussian mixture model"), as one :class:`~lfd_torch.eval.method.Method`.

A joint-space GMM (:class:`~lfd_torch.policies.corrections.CorrectionGMMPolicy`) cannot be expressed
in a target frame. This variant models the end-effector pose relative to the **target frame** ``T``,
the EE goal pose the receptacle defines (``env.goal_pos`` / ``env.goal_quat``: the fixture's position
and yaw composed with the part's offset and the locked orientation; it moves with the receptacle):

* position ``p_T = R_T^T (p - p_T0)`` (3), orientation in the target's tangent space, the
  frame-relative log map ``eta = log(conj(q_T) q)`` (:func:`lfd_torch.geometry.log_map`,
  ``form="frame"``, as :class:`~lfd_torch.policies.attractor.ReachModel`'s tangent variant does per
  frame; 3, half-angle), and the decaying variable ``x`` from 0 to 1 as the GMR input: D = 7;
* one task frame (J = 1) in a :class:`~lfd_torch.mixtures.TPGMM`: ``A = blockdiag(1, R_T, I_3)``,
  ``b = [0, p_T0, 0]``. The orientation block is the identity because ``eta`` is already taken
  relative to ``q_T``; the world orientation is ``q = q_T exp(eta)`` (exact, no first-order carrying
  of a tangent space between frames, which J = 1 does not need).

**Why no start / robot-base frame.** All demonstrations of a set share one receptacle pose, and their
starts scatter by +-1 cm / +-10 deg only, so a start frame's share in the product would be estimated
from five starts' scatter. The corrections happen at the insertion and rotation, where only the target
frame matters, and with two frames an added component would be split between them (its start-frame
copy pulls towards the training episode's start-relative pose). Instead the robot's actual start is
blended into the reference as in the joint-space method: the offset between the start and the
reference at ``x = 0``, in target-frame coordinates (position and ``eta``), fades out by a minimum-jerk
law over the first ``start_blend`` (25 %) of x.

**Execution: the Cartesian impedance controller** (the env's ``"pose"`` action: EE pose target,
zero feed-forward wrench, impedance phase ``impedance_phase``; 0 = the approaching gains, 6000 N/m).
IK would need a joint-3 choice and a per-step solve, and the joint-impedance tracking of an IK
solution is what the joint-space method already does; the Cartesian controller tracks the target-frame
plan mapped to the world directly, stays compliant in contact, and leaves the redundancy to its
null-space posture term.

Learning (sec. II-B): each demonstration's ``[p_T, l * eta]`` (``l`` = the lug reach, 20 mm, so a
rotation counts as the lug's arc length) is aligned by DTW to the medoid template, resampled to N,
paired with ``x``; K by BIC (``log N``, as the joint-space method) from a
:func:`~lfd_torch.mixtures.select_gmm` fit, the GMM taken as a one-frame TP-GMM.

Corrections (sec. II-C, eq. 6-8): training runs at the demonstrated receptacle pose, as in the
joint-space method, with the same simulated :class:`~lfd_torch.policies.corrections.Operator`. At an
unexpected collision at ``x~`` the operator's corrected joints ``y~_q`` are turned into the EE pose by
forward kinematics (so the operator's joint noise is in it), the pose into the model's world
variables ``[p, eta]`` at this episode's target frame, and
:func:`~lfd_torch.mixtures.add_tp_correction` adds one Gaussian: eq. 6's prior with ``alpha``, eq. 8's
``sigma_x`` in either reading (``sigma_x_form``; ``x~^-`` / ``x~^+`` from the original K centres),
``Sigma_y`` None = the output variances of the component most responsible at ``x~`` (in the world
axes of the episode; rotated into the frame) or ``sigma_y = (position variance [m^2], orientation
variance [rad^2, of eta])`` on the diagonal. The component is stored in the target frame
(``A^-1 (mu - b)``): the correction is an EE pose relative to the receptacle, and it moves with it.
The event's target-frame pose is in ``run_extensions()["corrections_target_frame"]``.

The episode life cycle (the training loop above, the plan playback, the collision bookkeeping and
the records) is :class:`~lfd_torch.policies.corrections_base.CorrectionLoopPolicy`, shared by the
joint-space and the target-frame policy; this module holds the model.

Strategies: ``"correction"`` (the method) and ``"none"`` (the uncorrected TP-GMM: one training
roll-out). Records have the joint-space method's metrics (``corrections_used``, ``collision_x``,
``collision_step``, ``operator_wrong``, ...).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lfd_torch.align import dtw_align, dtw_medoid, resample
from lfd_torch.data import DemonstrationSet
from lfd_torch.eval.method import EnvRequirements, EpisodeContext
from lfd_torch.geometry import exp_map, log_map, quat_align, quat_to_matrix
from lfd_torch.mixtures import TPGMM, add_tp_correction, select_gmm
from lfd_torch.policies.corrections import CorrectionEvent, OperatorConfig, _check, check_common_fields
from lfd_torch.policies.corrections_base import CorrectionLoopPolicy, build_policy_config

__all__ = [
    "CorrectionTPPolicyConfig",
    "CorrectionTPGMMPolicy",
    "target_frame",
    "pose_to_target",
    "target_to_pose",
]

_D = 7  # [x, p (3), eta (3)]
STRATEGIES = ("correction", "none")


def target_frame(goal_pos: Any, goal_quat: Any) -> tuple[torch.Tensor, torch.Tensor]:
    """The TP-GMM frame of a target pose: ``A`` (1, 7, 7) = blockdiag(1, R_T, I_3), ``b`` (1, 7).

    :param goal_pos: (3,) target (EE goal) position [m]. :param goal_quat: (4,) (w, x, y, z).
    """
    p = torch.as_tensor(np.asarray(goal_pos, float), dtype=torch.float64).reshape(-1)
    q = torch.as_tensor(np.asarray(goal_quat, float), dtype=torch.float64).reshape(-1)
    if p.shape != (3,) or q.shape != (4,) or not bool(torch.isfinite(p).all() and torch.isfinite(q).all()):
        raise ValueError(f"a target frame needs a finite position (3,) and quaternion (4,), got {p}, {q}")
    A = torch.eye(_D, dtype=torch.float64)
    A[1:4, 1:4] = quat_to_matrix(q)
    b = torch.zeros(_D, dtype=torch.float64)
    b[1:4] = p
    return A.unsqueeze(0), b.unsqueeze(0)


def pose_to_target(p: Any, q: Any, goal_pos: Any, goal_quat: Any) -> tuple[torch.Tensor, torch.Tensor]:
    """EE poses in the target frame: ``p_T = R_T^T (p - p_T0)`` (..., 3), ``eta = log(conj(q_T) q)``
    (..., 3) (quaternions put into ``q_T``'s hemisphere first)."""
    gp = torch.as_tensor(np.asarray(goal_pos, float), dtype=torch.float64)
    gq = torch.as_tensor(np.asarray(goal_quat, float), dtype=torch.float64)
    pt = torch.as_tensor(np.asarray(p, float), dtype=torch.float64)
    qt = quat_align(torch.as_tensor(np.asarray(q, float), dtype=torch.float64), gq)
    return (pt - gp) @ quat_to_matrix(gq), log_map(qt, gq.expand_as(qt), form="frame")


def target_to_pose(p_t: Any, eta: Any, goal_pos: Any, goal_quat: Any) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`pose_to_target`: world positions (..., 3), quaternions (..., 4)."""
    gp = torch.as_tensor(np.asarray(goal_pos, float), dtype=torch.float64)
    gq = torch.as_tensor(np.asarray(goal_quat, float), dtype=torch.float64)
    pt = torch.as_tensor(np.asarray(p_t, float), dtype=torch.float64)
    e = torch.as_tensor(np.asarray(eta, float), dtype=torch.float64)
    p = pt @ quat_to_matrix(gq).T + gp
    q = exp_map(e, gq.expand(*e.shape[:-1], 4), form="frame")
    return p.numpy(), q.numpy()


@dataclass(frozen=True)
class CorrectionTPPolicyConfig:
    """Options of :class:`CorrectionTPGMMPolicy` (module docstring).

    :param strategy: ``"correction"`` or ``"none"``. :param n_points: N per aligned demonstration.
    :param ks: candidate K for BIC. :param k: a fixed K (None: BIC). :param n_init: EM restarts.
    :param reg_covar: EM covariance floor. :param dtw_band: DTW Sakoe-Chiba radius (None: full).
    :param rotation_scale: [m/rad] weight of ``eta`` in the DTW features (default the lug reach).
    :param alpha: eq. 6's factor in (0, 1]. :param sigma_x_form: ``"variance"`` or ``"std"``.
    :param sigma_y: None or ``(position variance [m^2], orientation variance [rad^2])``, both > 0.
    :param max_corrections: the correction budget. :param start_blend: share of x of the start fade.
    :param correct_not_seated: also correct an episode that fails without a collision: at
        ``x~ = 1`` when not seated, at the abort's ``x~`` after an ``excessive_force`` abort.
    :param impedance_phase: the ``"pose"`` action's impedance phase in [0, 1] (0: 6000 N/m).
    :param train_seed: base seed of the training starts and the operator (with the run seed:
        :class:`~lfd_torch.policies.corrections_base.RunSeeds`). :param operator: :class:`OperatorConfig`.
    """

    strategy: str = "correction"
    n_points: int = 200
    ks: tuple[int, ...] = tuple(range(1, 13))
    k: int | None = None
    n_init: int = 2
    reg_covar: float = 1e-4
    dtw_band: int | None = None
    rotation_scale: float = 0.02
    alpha: float = 1.0
    sigma_x_form: str = "std"
    sigma_y: tuple[float, float] | None = None
    max_corrections: int = 8
    start_blend: float = 0.25
    correct_not_seated: bool = True
    impedance_phase: float = 0.0
    train_seed: int = 300_000
    operator: OperatorConfig = field(default_factory=OperatorConfig)

    def __post_init__(self) -> None:
        check_common_fields(self, STRATEGIES)
        _check(self.rotation_scale > 0, "rotation_scale", "> 0 m/rad", self.rotation_scale)
        _check(
            self.sigma_y is None
            or (len(self.sigma_y) == 2 and all(math.isfinite(v) and v > 0 for v in self.sigma_y)),
            "sigma_y", "None or (position variance, orientation variance), both > 0", self.sigma_y,
        )  # fmt: skip
        _check(0.0 <= self.impedance_phase <= 1.0, "impedance_phase", "in [0, 1]", self.impedance_phase)


def _build_config(params: Mapping[str, Any]) -> CorrectionTPPolicyConfig:
    p = dict(params)
    if p.get("sigma_y") is not None:
        p["sigma_y"] = tuple(float(v) for v in p["sigma_y"])
    return build_policy_config(CorrectionTPPolicyConfig, p, "TP corrections")


class CorrectionTPGMMPolicy(CorrectionLoopPolicy):
    """Seed 001's correction loop on a target-frame TP-GMM of the EE pose (module docstring).

    :param name: method name in the results. :param params: :class:`CorrectionTPPolicyConfig` fields.
    """

    what = "TP corrections"

    def __init__(self, name: str | None = None, **params: Any) -> None:
        super().__init__()
        self.cfg = _build_config(params)
        self.name = (
            name or {"correction": "tpgmm_corrections", "none": "tpgmm_no_correction"}[self.cfg.strategy]
        )
        self.tp: TPGMM | None = None
        self.tp_initial: TPGMM | None = None
        self.tp_history: list[TPGMM] = []  # the model before the corrections and after each one
        self.train_ee_target: list[np.ndarray] = []  # per training episode: (T, 3) EE positions, target frame
        self.corrections_target: list[list[float]] = []  # [x~, p_T (3), eta (3)] per correction
        self._scratch: Any = None

    def env_requirements(self) -> EnvRequirements:
        return EnvRequirements(action_mode="pose")

    # ------------------------------------------------------------------ learning (sec. II-B)
    def fit(self, demos: DemonstrationSet) -> CorrectionTPGMMPolicy:
        """Target-frame features -> DTW -> resample to N -> EM, K by BIC (module docstring)."""
        if len(demos) < 1:
            raise ValueError("the TP corrections policy needs at least one demonstration")
        for i, d in enumerate(demos):
            if d.ee_position is None or d.ee_quaternion is None or d.goal_pose is None:
                raise ValueError(f"demonstration {i} has no EE poses or goal pose (the TP policy needs them)")
        c = self.cfg
        feats = []
        for d in demos:
            pt, eta = pose_to_target(
                d.ee_position, d.ee_quaternion, d.goal_pose.position, d.goal_pose.quaternion
            )
            feats.append(torch.cat([pt, c.rotation_scale * eta], -1))
        if demos[0].joint_positions is not None:
            self.joint3 = float(torch.cat([d.joint_positions[:, 2].double() for d in demos]).mean())
        t = 0 if len(feats) == 1 else dtw_medoid(feats, band=c.dtw_band, backend="torch")
        aligned, _ = dtw_align(feats, feats[t], band=c.dtw_band, backend="torch")  # (M, R, 6)
        data = resample(aligned, c.n_points).clone()  # (M, N, 6)
        data[..., 3:] /= c.rotation_scale
        x = torch.linspace(0.0, 1.0, c.n_points, dtype=torch.float64)
        pts = torch.cat([x.expand(len(feats), -1).unsqueeze(-1), data], -1)  # (M, N, 7)
        self.data_x = pts.numpy()
        X = pts.reshape(-1, _D)
        ks = [c.k] if c.k is not None else [k for k in c.ks if k * 2 <= X.shape[0]]
        sel = select_gmm(X, ks=ks, n_init=c.n_init, reg_covar=c.reg_covar, seed=0, progress=False)
        g = sel.model
        self.bic_k = int(sel.best_k)
        self.tp = self.tp_initial = TPGMM.from_params(
            g.weights, g.means.unsqueeze(0), g.covariances.unsqueeze(0), **g.fit_config()
        )
        self.tp_history = [self.tp]
        self.train_ee_target = []
        self.template_duration = (len(feats[t]) - 1) / float(demos.fps)
        self.demos = demos
        return self

    def reference(self, n: int, goal_pos: Any, goal_quat: Any, tp: TPGMM | None = None) -> np.ndarray:
        """TP-GMR at ``n`` points of x in [0, 1] for a target pose: (n, 6) ``[p (world), eta]``."""
        model = self.tp if tp is None else tp
        if model is None:
            raise RuntimeError("the policy is not fitted: call fit (or learn) first")
        A, b = target_frame(goal_pos, goal_quat)
        x = torch.linspace(0.0, 1.0, n, dtype=torch.float64)
        mean, _ = model.predict(x, A, b, [0], list(range(1, _D)))
        return mean.detach().numpy().copy()

    def _ee_pose_of(self, env: Any, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics: the EE site pose for joints ``q`` (7,) (a scratch MjData)."""
        import mujoco

        if self._scratch is None or self._scratch[0] is not env.model:
            self._scratch = (env.model, mujoco.MjData(env.model))
        model, data = self._scratch
        h = env.driver.handles
        data.qpos[h.qpos_adr] = q
        mujoco.mj_kinematics(model, data)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[h.ee_site_id])
        return data.site_xpos[h.ee_site_id].copy(), quat

    def correction_target(self, env: Any, x_tilde: float, y_joints: np.ndarray) -> torch.Tensor:
        """The world variables ``[p, eta]`` (6,) of the operator's corrected joints at this episode's
        target frame (``eta`` relative to the target orientation)."""
        p, q = self._ee_pose_of(env, np.asarray(y_joints, float))
        pt, eta = pose_to_target(p, q, env.goal_pos, env.goal_quat)
        pw = pt @ quat_to_matrix(torch.as_tensor(env.goal_quat, dtype=torch.float64)).T + torch.as_tensor(
            env.goal_pos, dtype=torch.float64
        )
        return torch.cat([pw, eta])

    def add_correction(self, env: Any, x_tilde: float, y_joints: np.ndarray) -> TPGMM:
        """One Gaussian (eq. 6-8) at ``x~`` for the operator's joints, stored in the target frame."""
        if self.tp is None or self.bic_k is None:
            raise RuntimeError("the policy is not fitted: call fit (or learn) first")
        c = self.cfg
        y = self.correction_target(env, x_tilde, y_joints)
        A, b = target_frame(env.goal_pos, env.goal_quat)
        sy = None
        if c.sigma_y is not None:
            sy = torch.tensor([c.sigma_y[0]] * 3 + [c.sigma_y[1]] * 3, dtype=torch.float64)
        self.tp = add_tp_correction(
            self.tp, float(x_tilde), y, A, b, alpha=c.alpha, sigma_y=sy,
            sigma_x_form=c.sigma_x_form,  # type: ignore[arg-type]
            original_components=self.bic_k,
        )  # fmt: skip
        self.corrections_target.append([float(v) for v in self.tp.means[0, -1]])
        self.tp_history.append(self.tp)
        return self.tp

    # ------------------------------------------------------------------ reinforcement (sec. II-C)
    def _n_components(self) -> int:
        return 0 if self.tp is None else self.tp.n_components

    def _add_operator_correction(self, env: Any, event: CorrectionEvent, y_joints: np.ndarray) -> None:
        self.add_correction(env, event.x_tilde, y_joints)

    def _after_training_episode(self, trace: Any, env: Any) -> None:
        R = quat_to_matrix(torch.as_tensor(env.goal_quat, dtype=torch.float64)).numpy()
        self.train_ee_target.append((np.asarray(trace.executed, float) - env.goal_pos) @ R)

    # ------------------------------------------------------------------ acting
    def reset(self, context: EpisodeContext) -> None:
        env = context.env
        c = self.cfg
        self.n_plan = max(2, int(round(self.template_duration / env.dt)) + 1)
        ref = self.reference(self.n_plan, env.goal_pos, env.goal_quat)  # (n, 6) [p world, eta]
        R = quat_to_matrix(torch.as_tensor(env.goal_quat, dtype=torch.float64)).numpy()
        local = np.concatenate([(ref[:, :3] - env.goal_pos) @ R, ref[:, 3:]], -1)  # target frame
        p0, q0 = env.driver.ee_pose()
        pt0, eta0 = pose_to_target(p0, q0, env.goal_pos, env.goal_quat)
        off = np.concatenate([pt0.numpy(), eta0.numpy()]) - local[0]
        s = np.clip(np.linspace(0.0, 1.0, self.n_plan) / c.start_blend, 0.0, 1.0)
        fade = 1.0 - s**3 * (10 - 15 * s + 6 * s**2)
        local = local + fade[:, None] * off
        p, q = target_to_pose(local[:, :3], local[:, 3:], env.goal_pos, env.goal_quat)
        n = self.n_plan
        self._episode_plan = np.concatenate([p, q, np.zeros((n, 6)), np.full((n, 1), c.impedance_phase)], -1)
        self._begin_episode(env)

    def episode_trace(self) -> dict[str, Any]:
        env = self._env
        out = super().episode_trace()
        if env is not None:  # the episode's target (the plots map the model to moved receptacles)
            out["goal_pos"] = np.asarray(env.goal_pos, float).copy()
            out["goal_quat"] = np.asarray(env.goal_quat, float).copy()
        return out

    def _extra_extensions(self) -> dict[str, Any]:
        return {"corrections_target_frame": self.corrections_target}

    def run_plots(self, output_dir: Path, traces: Mapping[str, Sequence[Any]]) -> list[Path]:
        """Fig. 4 / 6 in the target frame (the GMM over x and TP-GMR before / after, the added
        Gaussians marked) and Fig. 8 (the corrections in Cartesian space: target frame, and world
        frame at a moved receptacle): ``corrections_tp_target_frame.png`` and
        ``corrections_tp_cartesian.png``."""
        from lfd_torch.policies.corrections_plots import plot_tp_cartesian, plot_tp_target_frame

        if self.tp is None or self.data_x is None:
            return []
        out = Path(output_dir)
        return [
            plot_tp_target_frame(self, out / "corrections_tp_target_frame.png"),
            plot_tp_cartesian(self, traces, out / "corrections_tp_cartesian.png"),
        ]
