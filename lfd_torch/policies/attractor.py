r"""Virtual spring-damper attractors and full-pose TP-GMM on the trunk robot (seed 004 sec. 3-5).

**Attractor encoding** (seed 004 eq. 1-2, after Silverio et al. 2015 and Ude et al. 2014). A virtual
unit mass at the end-effector follows

* ``a = k^P (x_hat^p - x^p) - k^V v`` (eq. 1), so ``x_hat^p = x^p + (a + k^V v) / k^P``;
* ``dw = 2 k^O log(x_hat^o * conj(x^o)) - k^W w`` (eq. 2, ``log`` the half-angle quaternion log of
  :mod:`lfd_torch.geometry.quaternion`, so ``2 log`` is the rotation vector), so
  ``x_hat^o = exp((dw + k^W w) / (2 k^O)) * x^o``.

:func:`encode_attractors` inverts both on a demonstration (velocities and accelerations by central
differences, the angular velocity from ``q_{n+1} conj(q_{n-1})``); :func:`integrate_attractors`
reproduces a pose trajectory from an attractor trajectory (semi-implicit Euler, sub-stepped). With
the paper's gains ``k^P 500, k^V 50, k^O 250, k^W 25`` the damping ratios are
``zeta_P = k^V / (2 sqrt(k^P)) = 1.118`` and ``zeta_O = k^W / (2 sqrt(k^O)) = 0.791`` (eq. 2's factor 2
is absorbed by the half-angle log: for small errors ``dw = k^O theta - k^W w``), not the critically
damped system the paper says; :meth:`AttractorGains.critically_damped` gives ``k^V = 2 sqrt(k^P)``
(44.72) and ``k^W = 2 sqrt(k^O)`` (31.62).

**Full-pose TP-GMM, quaternion-matrix form** (sec. 4, eq. 3-4): ``xi = [t, x_hat^p (3), x_hat^o (4)]``
(D = 8), task frames ``A_j = blockdiag(1, R_j, Q_j)``, ``b_j = [0, o_j, 0]`` with ``Q_j`` the 4 x 4
left quaternion-product matrix of the frame's orientation (``Q_j^-1 q = conj(q_j) * q``), built by
:func:`lfd_torch.geometry.frames_from_poses` and fitted / reproduced by the project's
:class:`~lfd_torch.mixtures.TPGMM` unchanged (EM on ``X^(j) = A_j^-1 (xi - b_j)``, eq. 3's product of
the linearly transformed Gaussians, GMR on ``t``). The regressed quaternion is renormalised. Double
cover: the frames' quaternions are put into the hemisphere of the first frame's, every demonstration's
attractor quaternions into that hemisphere too (so all frames see one consistent sign), and a new
frame whose transformed component means point into the other hemisphere than frame 1's is negated
(``Q(-q) = -Q(q)``) before the product.

**Tangent-space variant** (beyond the paper): the orientation seen from frame ``j`` is the
frame-relative log ``log(conj(q_j) * x_hat^o)`` (3-D, D = 7), fitted with the same TPGMM on the
projected data; for reproduction each frame's component is carried to a common tangent space at
``q_a`` (the chordal mean of the frames' component orientations): mean ``log(conj(q_a) q_j
exp(mu_eta))``, covariance rotated by ``R(conj(q_a) q_j)`` (first order), then the product over frames
and GMR as above, and ``q = q_a exp(eta)``.

**Fusion order** (``ReachModel.fusion``). ``"components"`` is eq. 3: the product of the frames'
transformed components, then GMR on ``t``. ``"outputs"`` conditions each frame's transformed mixture on
``t`` first and multiplies the J conditional Gaussians (the TP-GMR form of pbdlib's ``demo_TPGMR01``;
:meth:`~lfd_torch.mixtures.TPGMM.predict` ``fusion="outputs"``). Time is not transformed by any frame,
so both are defined, and for one component they agree (``p_1(t, x) p_2(t, x)`` conditioned on ``t`` is
``p_1(x | t) p_2(x | t)``). With several components they differ in the responsibilities: the joint
product moves a component's time mean when the frames' world-frame means disagree (the loose frame's
position-time correlation pulls it), so at ``t = T`` the responsibility can fall on another component,
whose regression extrapolated to ``T`` lies far off. Measured on the trunk (3 demonstrations, one novel
start / goal pair, tangent form): each frame alone ends within 0.03 m of the goal; the product moved the
end component's time mean from 5.00 s to 2.57 s (T = 6.03 s), the responsibility at ``T`` went to a
component whose fused time mean is 2.94 s, and the reference ended 0.31 m off; per-frame GMR weights
the end component in both frames (1.00) and ends 0.017 m off.

**Tracking** (experiment 2, time-invariant): ``xi = [o^cup (3), x_hat^p, x_hat^o]`` (D = 10), frame 1
the moving cup, frame 2 the robot base. With eq. 4's substitution ``b = o^cup``, ``A = R^cup`` for the
*input* rows too, the cup's position seen from the cup frame is identically zero and carries no
information; here the input rows are ``A_in = I``, ``b_in = 0`` in both frames (the cup position in
base coordinates is the input every frame sees), ``input_frame="object"`` keeps the literal form to
show the difference.

:class:`TrunkAttractorPolicy` is the :class:`~lfd_torch.eval.method.Method` that runs all of it
through :func:`lfd_torch.eval.pipeline.run_experiment` on ``lfd_torch/TrunkReach-v0`` /
``lfd_torch/TrunkTrack-v0``; its ``act`` returns the env's 13-d pose action (reference pose and
velocity of the virtual mass) for the trunk's task-space controller.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from lfd_torch.align import resample
from lfd_torch.eval.method import EnvRequirements, EpisodeContext, Method, Observation, Transition
from lfd_torch.geometry import (
    block_diag_frames,
    exp_map,
    frames_from_poses,
    log_map,
    quat_conj,
    quat_exp,
    quat_left_matrix,
    quat_log,
    quat_mean,
    quat_mul,
    quat_slerp,
    quat_to_matrix,
    quat_to_rotvec,
)
from lfd_torch.mixtures import TPGMM
from lfd_torch.mixtures.gaussian import product_of_gaussians
from lfd_torch.mixtures.gmr import condition_mixture, condition_shared

__all__ = [
    "AttractorGains",
    "encode_attractors",
    "integrate_attractors",
    "angular_velocity",
    "ReachModel",
    "TrackModel",
    "TrunkAttractorPolicy",
    "align_to",
]

Orientation = Literal["quaternion", "tangent"]
Fusion = Literal["components", "outputs"]


# ------------------------------------------------------------------------------------------ gains
@dataclass(frozen=True)
class AttractorGains:
    """Stiffness and damping of the virtual spring-dampers (seed 004 sec. 5: 500 / 50 / 250 / 25)."""

    kp: float = 500.0
    kv: float = 50.0
    ko: float = 250.0
    kw: float = 25.0

    def __post_init__(self) -> None:
        for name in ("kp", "kv", "ko", "kw"):
            if not getattr(self, name) > 0:
                raise ValueError(f"AttractorGains.{name} must be > 0, got {getattr(self, name)!r}")

    @property
    def position_damping_ratio(self) -> float:
        """``k^V / (2 sqrt(k^P))`` of eq. 1."""
        return self.kv / (2.0 * math.sqrt(self.kp))

    @property
    def orientation_damping_ratio(self) -> float:
        """``k^W / (2 sqrt(k^O))`` of eq. 2 (small errors: ``dw = k^O theta - k^W w``)."""
        return self.kw / (2.0 * math.sqrt(self.ko))

    @classmethod
    def critically_damped(cls, kp: float = 500.0, ko: float = 250.0) -> AttractorGains:
        """``k^V = 2 sqrt(k^P)``, ``k^W = 2 sqrt(k^O)`` (damping ratio exactly 1)."""
        return cls(kp=kp, kv=2.0 * math.sqrt(kp), ko=ko, kw=2.0 * math.sqrt(ko))


# ------------------------------------------------------------------------------------------ encoding
def _diff(x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Central differences of ``x (N, d)`` over non-uniform times ``t (N,)`` (one-sided at the ends)."""
    return torch.gradient(x, spacing=(t,), dim=0)[0]


def angular_velocity(q: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """World-frame angular velocity (N, 3) of a quaternion trajectory ``q (N, 4)`` at times ``t (N,)``:
    the rotation vector of ``q_{n+1} conj(q_{n-1})`` over ``t_{n+1} - t_{n-1}`` (one-sided at the ends)."""
    if q.shape[0] < 2:
        raise ValueError(f"angular_velocity needs >= 2 samples, got {q.shape[0]}")
    nxt = torch.cat([q[1:], q[-1:]])
    prv = torch.cat([q[:1], q[:-1]])
    tn = torch.cat([t[1:], t[-1:]])
    tp = torch.cat([t[:1], t[:-1]])
    rv = quat_to_rotvec(quat_mul(nxt, quat_conj(prv)), validate=False)
    return rv / (tn - tp).unsqueeze(-1)


def encode_attractors(
    t: torch.Tensor, p: torch.Tensor, q: torch.Tensor, gains: AttractorGains = AttractorGains()
) -> tuple[torch.Tensor, torch.Tensor]:
    """Attractor trajectories of one demonstration by inverting eq. 1-2 (module docstring).

    :param t: (N,) times [s]. :param p: (N, 3) positions. :param q: (N, 4) unit quaternions (w, x, y, z),
        sign-continuous.
    :return: ``x_hat^p`` (N, 3), ``x_hat^o`` (N, 4) (in the hemisphere of ``q``).
    """
    t = torch.as_tensor(t, dtype=torch.float64)
    p = torch.as_tensor(p, dtype=torch.float64)
    q = torch.as_tensor(q, dtype=torch.float64)
    if p.shape != (t.shape[0], 3) or q.shape != (t.shape[0], 4):
        raise ValueError(
            f"encode_attractors needs t (N,), p (N, 3), q (N, 4); got {t.shape}, {p.shape}, {q.shape}"
        )
    v = _diff(p, t)
    a = _diff(v, t)
    p_hat = p + (a + gains.kv * v) / gains.kp
    w = angular_velocity(q, t)
    dw = _diff(w, t)
    eta = (dw + gains.kw * w) / (2.0 * gains.ko)
    q_hat = quat_mul(quat_exp(eta), q)
    return p_hat, q_hat


def integrate_attractors(
    p_hat: torch.Tensor,
    q_hat: torch.Tensor,
    dt: float,
    p0: torch.Tensor,
    q0: torch.Tensor,
    v0: torch.Tensor | None = None,
    w0: torch.Tensor | None = None,
    gains: AttractorGains = AttractorGains(),
    substeps: int = 10,
    p_hat0: torch.Tensor | None = None,
    q_hat0: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Reproduce a pose trajectory from attractors by integrating eq. 1-2 (semi-implicit Euler).

    :param p_hat: (N, 3), :param q_hat: (N, 4) attractors at the ends of steps of ``dt`` [s]; within a
        step the attractor moves linearly (slerp) from the previous one (``p_hat0`` / ``q_hat0`` before
        the first step; default: the first attractor, held).
    :param p0, q0: initial pose; :param v0, w0: initial velocities (default 0).
    :param substeps: Euler sub-steps per ``dt``.
    :return: positions (N, 3), quaternions (N, 4), velocities (N, 3), angular velocities (N, 3): the
        state at the end of each step.
    """
    p = torch.as_tensor(p0, dtype=torch.float64).clone()
    q = torch.as_tensor(q0, dtype=torch.float64).clone()
    v = (
        torch.zeros(3, dtype=torch.float64)
        if v0 is None
        else torch.as_tensor(v0, dtype=torch.float64).clone()
    )
    w = (
        torch.zeros(3, dtype=torch.float64)
        if w0 is None
        else torch.as_tensor(w0, dtype=torch.float64).clone()
    )
    h = dt / substeps
    prev_p = p_hat[0] if p_hat0 is None else torch.as_tensor(p_hat0, dtype=torch.float64)
    prev_q = q_hat[0] if q_hat0 is None else torch.as_tensor(q_hat0, dtype=torch.float64)
    frac = torch.arange(1, substeps + 1, dtype=torch.float64) / substeps
    out_p, out_q, out_v, out_w = [], [], [], []
    for n in range(p_hat.shape[0]):
        ph_s = prev_p + (p_hat[n] - prev_p) * frac[:, None]
        qh_s = quat_slerp(align_to(prev_q, q_hat[n]), q_hat[n], frac)
        for i in range(substeps):
            ph, qh = ph_s[i], qh_s[i]
            v = v + h * (gains.kp * (ph - p) - gains.kv * v)
            p = p + h * v
            w = w + h * (2.0 * gains.ko * quat_log(quat_mul(qh, quat_conj(q)), validate=False) - gains.kw * w)
            q = quat_mul(quat_exp(0.5 * h * w, validate=False), q)
            q = q / q.norm()
        prev_p, prev_q = p_hat[n], q_hat[n]
        out_p.append(p)
        out_q.append(q)
        out_v.append(v)
        out_w.append(w)
    return torch.stack(out_p), torch.stack(out_q), torch.stack(out_v), torch.stack(out_w)


def align_to(q: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
    """``q`` (..., 4) negated where ``q . ref < 0`` (``ref`` broadcast)."""
    s = torch.where((q * ref).sum(-1, keepdim=True) < 0, -1.0, 1.0).to(q.dtype)
    return q * s


# ------------------------------------------------------------------------------------------ models
def _frames_reach(frames_p: torch.Tensor, frames_q: torch.Tensor, orientation: Orientation) -> tuple:
    """A (J, D, D), b (J, D) of fixed frames; quaternions aligned to frame 0's hemisphere."""
    fq = align_to(frames_q, frames_q[..., :1, :])
    f = frames_from_poses(frames_p, fq, input="time", with_quaternion=orientation == "quaternion")
    return f.A, f.b, fq


@dataclass
class ReachModel:
    """Full-pose TP-GMM of the point-to-point task over ``[t, x_hat^p, x_hat^o]`` (module docstring).

    :ivar orientation: ``"quaternion"`` (D = 8, eq. 3-4) or ``"tangent"`` (D = 7).
    :ivar fusion: ``"components"`` (eq. 3: product, then GMR) or ``"outputs"`` (GMR per frame, then
        product); module docstring, "Fusion order".
    """

    n_components: int = 3
    orientation: Orientation = "quaternion"
    fusion: Fusion = "components"
    n_points: int = 100
    reg_covar: float = 1e-4
    seed: int = 0
    gains: AttractorGains = field(default_factory=AttractorGains)
    tpgmm: TPGMM | None = None
    duration: float = 0.0
    X_frames: torch.Tensor | None = None
    demos_world: list[torch.Tensor] = field(default_factory=list)
    attractors_world: list[torch.Tensor] = field(default_factory=list)
    frame_names: tuple[str, ...] = ("start", "goal")

    def __post_init__(self) -> None:
        if self.orientation not in ("quaternion", "tangent"):
            raise ValueError(f"orientation must be 'quaternion' or 'tangent', got {self.orientation!r}")
        if self.fusion not in ("components", "outputs"):
            raise ValueError(f"fusion must be 'components' or 'outputs', got {self.fusion!r}")

    def fit(
        self,
        times: Sequence[torch.Tensor],
        positions: Sequence[torch.Tensor],
        quaternions: Sequence[torch.Tensor],
        frames_p: torch.Tensor,
        frames_q: torch.Tensor,
    ) -> ReachModel:
        """:param times / positions / quaternions: per demonstration (N_m,), (N_m, 3), (N_m, 4).
        :param frames_p: (M, J, 3), :param frames_q: (M, J, 4) the demonstrations' frames."""
        M = len(times)
        if M < 1:
            raise ValueError("ReachModel.fit needs at least one demonstration")
        self.duration = float(np.mean([float(t[-1] - t[0]) for t in times]))
        N = self.n_points
        xs, A_all, b_all = [], [], []
        for m in range(M):
            t = torch.as_tensor(times[m], dtype=torch.float64)
            t = t - t[0]
            ph, qh = encode_attractors(t, positions[m], quaternions[m], self.gains)
            A, b, fq = _frames_reach(frames_p[m].double(), frames_q[m].double(), self.orientation)
            qh = align_to(qh, fq[0])
            qh = align_to(qh, qh[:1])
            s = torch.linspace(0, 1, N, dtype=torch.float64)
            ph_r = resample(ph, N, times=t)
            qh_r = resample(qh, N, times=t)
            qh_r = qh_r / qh_r.norm(dim=-1, keepdim=True)
            tt = (s * self.duration).unsqueeze(-1)
            self.attractors_world.append(torch.cat([ph_r, qh_r], -1))
            self.demos_world.append(torch.as_tensor(positions[m], dtype=torch.float64))
            if self.orientation == "quaternion":
                xs.append(torch.cat([tt, ph_r, qh_r], -1))
                A_all.append(A)
                b_all.append(b)
            else:
                xs.append(self._tangent_local(tt, ph_r, qh_r, frames_p[m].double(), fq))
        if self.orientation == "quaternion":
            from lfd_torch.geometry import project_demos_to_frames

            X = project_demos_to_frames(torch.stack(xs), torch.stack(A_all), torch.stack(b_all))
        else:
            X = torch.cat(xs, dim=1)  # (J, M N, 7)
        self.X_frames = X.reshape(X.shape[0], M, N, X.shape[-1])
        self.tpgmm = TPGMM(
            n_components=self.n_components, reg_covar=self.reg_covar, seed=self.seed, n_init=3
        ).fit(X)
        return self

    @staticmethod
    def _tangent_local(tt, ph, qh, fp, fq) -> torch.Tensor:
        out = []
        for j in range(fp.shape[0]):
            R = quat_to_matrix(fq[j])
            pl = (ph - fp[j]) @ R
            el = log_map(qh, fq[j], form="frame")
            out.append(torch.cat([tt, pl, el], -1))
        return torch.stack(out)  # (J, N, 7)

    # -------------------------------------------------------------- reproduction
    def _frames_hemisphere(self, A: torch.Tensor) -> torch.Tensor:
        """Negate the quaternion block of frame j > 0 whose transformed component orientations point
        into the other hemisphere than frame 0's (double cover of the frames' quaternions)."""
        assert self.tpgmm is not None
        mu = self.tpgmm.means  # (J, K, 8)
        A = A.clone()
        ref = (A[0, 4:, 4:] @ mu[0, :, 4:].T).T  # (K, 4)
        for j in range(1, A.shape[0]):
            qj = (A[j, 4:, 4:] @ mu[j, :, 4:].T).T
            if float((qj * ref).sum()) < 0:
                A[j, 4:, 4:] = -A[j, 4:, 4:]
        return A

    def predict(
        self, frames_p: torch.Tensor, frames_q: torch.Tensor, n: int | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Attractor trajectory for new frames (J, 3), (J, 4) over ``[0, duration]``.

        :return: times (n,), ``x_hat^p`` (n, 3), ``x_hat^o`` (n, 4) unit, sign-continuous.
        """
        assert self.tpgmm is not None, "fit first"
        n = n or self.n_points
        t = torch.linspace(0, self.duration, n, dtype=torch.float64)
        fp, fq = frames_p.double(), frames_q.double()
        if self.orientation == "quaternion":
            A, b, fq = _frames_reach(fp, fq, "quaternion")
            A = self._frames_hemisphere(A)
            mean, _ = self.tpgmm.predict(t, A, b, in_dims=[0], out_dims=list(range(1, 8)), fusion=self.fusion)
            ph, qh = mean[:, :3], mean[:, 3:]
            qh = qh / qh.norm(dim=-1, keepdim=True)
        else:
            ph, qh = self._predict_tangent(t, fp, align_to(fq, fq[:1]))
        for i in range(1, n):
            qh[i] = align_to(qh[i], qh[i - 1])
        return t, ph, qh

    def plotted_components(
        self, frames_p: torch.Tensor, frames_q: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, str]:
        """The world-frame position Gaussians this model's fusion order combines, for Fig. 2.

        ``fusion="components"``: eq. 3's product, means (K, 3), covariances (K, 3, 3).
        ``fusion="outputs"``: no product of components is formed (GMR runs per frame), so each frame's
        transformed components are returned, means (J * K, 3), covariances (J * K, 3, 3).

        :param frames_p: (J, 3).  :param frames_q: (J, 4).
        :return: means, covariances, a label naming which of the two they are.
        """
        if self.fusion == "components":
            m, c = self.fused_components(frames_p, frames_q)
            return m, c, "fused Gaussians (eq. 3)"
        m, c = self.frame_components(frames_p, frames_q)
        return m.reshape(-1, 3), c.reshape(-1, 3, 3), "frame Gaussians (GMR per frame, then product)"

    def frame_components(
        self, frames_p: torch.Tensor, frames_q: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Each frame's position Gaussians in the world, ``A_j mu_jk + b_j``.

        :return: means (J, K, 3), covariances (J, K, 3, 3)."""
        assert self.tpgmm is not None
        fp, fq = frames_p.double(), frames_q.double()
        if self.orientation == "quaternion":
            A, b, _ = _frames_reach(fp, fq, "quaternion")
            A = self._frames_hemisphere(A)  # (J, D, D)
            mu, cov = self.tpgmm.means, self.tpgmm.covariances  # (J, K, D), (J, K, D, D)
            m = (A.unsqueeze(1) @ mu.unsqueeze(-1)).squeeze(-1) + b.unsqueeze(1)
            c = A.unsqueeze(1) @ cov @ A.unsqueeze(1).transpose(-1, -2)
            return m[..., 1:4], c[..., 1:4, 1:4]
        m, c, _ = self._transform_tangent(fp, align_to(fq, fq[:1]))
        return m[..., 1:4], c[..., 1:4, 1:4]

    def fused_components(
        self, frames_p: torch.Tensor, frames_q: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """World-frame position Gaussians of the product of frames (eq. 3): means (K, 3), covs (K, 3, 3).

        This is what ``fusion="components"`` conditions on; see :meth:`plotted_components`."""
        assert self.tpgmm is not None
        fp, fq = frames_p.double(), frames_q.double()
        if self.orientation == "quaternion":
            A, b, _ = _frames_reach(fp, fq, "quaternion")
            _, m, c = self.tpgmm.fuse(self._frames_hemisphere(A), b)
            return m[0, :, 1:4], c[0, :, 1:4, 1:4]
        m, c, _ = self._fuse_tangent(fp, align_to(fq, fq[:1]))
        return m[:, 1:4], c[:, 1:4, 1:4]

    def _transform_tangent(
        self, fp: torch.Tensor, fq: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The frames' components in world position / tangent-at-``q_a`` coordinates.

        :return: means (J, K, 7), covariances (J, K, 7, 7), ``q_a`` (4,).
        """
        assert self.tpgmm is not None
        mu, cov, w = self.tpgmm.means, self.tpgmm.covariances, self.tpgmm.weights  # (J, K, 7)
        J = mu.shape[0]
        qw = torch.stack([exp_map(mu[j, :, 4:], fq[j], form="frame") for j in range(J)])  # (J, K, 4)
        q_a = quat_mean(qw.reshape(-1, 4), weights=w.repeat(J))
        means, covs = [], []
        for j in range(J):
            R = quat_to_matrix(fq[j])
            Rrel = quat_to_matrix(quat_mul(quat_conj(q_a), fq[j]))
            eta = log_map(qw[j], q_a, form="frame")  # (K, 3)
            A = torch.zeros(7, 7, dtype=mu.dtype)
            A[0, 0] = 1.0
            A[1:4, 1:4] = R
            A[4:, 4:] = Rrel
            means.append(torch.cat([mu[j, :, :1], mu[j, :, 1:4] @ R.T + fp[j], eta], -1))
            covs.append(A @ cov[j] @ A.T)
        return torch.stack(means), torch.stack(covs), q_a

    def _fuse_tangent(
        self, fp: torch.Tensor, fq: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Eq. 3's product of the transformed components: means (K, 7), covariances (K, 7, 7), q_a."""
        means, covs, q_a = self._transform_tangent(fp, fq)
        fm, fc = product_of_gaussians(means, covs)
        return fm, fc, q_a

    def _predict_tangent(
        self, t: torch.Tensor, fp: torch.Tensor, fq: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        assert self.tpgmm is not None
        log_w = torch.log(self.tpgmm.weights)
        out = list(range(1, 7))
        if self.fusion == "components":
            fm, fc, q_a = self._fuse_tangent(fp, fq)
            mean, _, _ = condition_shared(log_w, fm, fc, t.unsqueeze(-1), [0], out)
        else:
            means, covs, q_a = self._transform_tangent(fp, fq)
            J = means.shape[0]
            m_j, c_j, _ = condition_shared(
                log_w.expand(J, -1), means, covs, t.unsqueeze(-1).expand(J, -1, -1), [0], out
            )  # (J, n, 6), (J, n, 6, 6)
            mean, _ = product_of_gaussians(m_j, c_j)
        return mean[:, :3], exp_map(mean[:, 3:], q_a, form="frame")


@dataclass
class TrackModel:
    """Time-invariant TP-GMM of the tracking task over ``[o^cup, x_hat^p, x_hat^o]`` (module docstring).

    :ivar input_frame: ``"world"`` (input rows ``A_in = I``, ``b_in = 0`` in every frame: informative)
        or ``"object"`` (eq. 4's literal substitution, ``A_in = R^cup``, ``b_in = o^cup``: the input is
        identically zero in the cup frame).
    """

    n_components: int = 5
    orientation: Orientation = "quaternion"
    input_frame: Literal["world", "object"] = "world"
    reg_covar: float = 1e-4
    seed: int = 0
    stride: int = 2
    gains: AttractorGains = field(default_factory=AttractorGains)
    tpgmm: TPGMM | None = None
    X_frames: torch.Tensor | None = None
    frame_names: tuple[str, ...] = ("cup", "base")

    def frames(self, cup_p: torch.Tensor, cup_q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-step frames A (2, N, 10, 10), b (2, N, 10) for cup poses (N, 3), (N, 4)."""
        n = cup_p.shape[0]
        eye3 = torch.eye(3, dtype=torch.float64).expand(n, 3, 3)
        R = quat_to_matrix(cup_q)
        zero3 = torch.zeros(n, 3, dtype=torch.float64)
        a_in, b_in = (eye3, zero3) if self.input_frame == "world" else (R, cup_p)
        f_cup = block_diag_frames(
            (a_in, b_in), (R, cup_p), (quat_left_matrix(cup_q), torch.zeros(n, 4, dtype=torch.float64))
        )
        f_base = block_diag_frames(
            (eye3, zero3),
            (eye3, zero3),
            (torch.eye(4, dtype=torch.float64).expand(n, 4, 4), torch.zeros(n, 4, dtype=torch.float64)),
        )
        return torch.stack([f_cup.A, f_base.A]), torch.stack([f_cup.b, f_base.b])

    def fit(
        self,
        times: Sequence[torch.Tensor],
        positions: Sequence[torch.Tensor],
        quaternions: Sequence[torch.Tensor],
        cup_positions: Sequence[torch.Tensor],
        cup_quaternions: Sequence[torch.Tensor],
    ) -> TrackModel:
        from lfd_torch.geometry import project_to_frames

        X_all = []
        self._ref = None
        for m in range(len(times)):
            t = torch.as_tensor(times[m], dtype=torch.float64)
            ph, qh = encode_attractors(t, positions[m], quaternions[m], self.gains)
            cp = torch.as_tensor(cup_positions[m], dtype=torch.float64)
            cq = torch.as_tensor(cup_quaternions[m], dtype=torch.float64)
            cq = align_to(cq, cq[:1])
            qh = align_to(qh, cq)
            sl = slice(None, None, self.stride)
            ph, qh, cp, cq = ph[sl], qh[sl], cp[sl], cq[sl]
            xi = torch.cat([cp, ph, qh], -1)
            if self.orientation == "quaternion":
                A, b = self.frames(cp, cq)
                X_all.append(project_to_frames(xi, A, b))  # (2, N, 10)
            else:
                R = quat_to_matrix(cq)
                in_cup = cp if self.input_frame == "world" else torch.einsum("nji,nj->ni", R, cp - cp)
                cup = torch.cat(
                    [in_cup, torch.einsum("nji,nj->ni", R, ph - cp), log_map(qh, cq, form="frame")], -1
                )
                base = torch.cat([cp, ph, quat_log(align_to(qh, qh.new_tensor([1.0, 0, 0, 0])))], -1)
                X_all.append(torch.stack([cup, base]))
        X = torch.cat(X_all, dim=1)
        self.X_frames = X.unsqueeze(1)
        self.tpgmm = TPGMM(
            n_components=self.n_components, reg_covar=self.reg_covar, seed=self.seed, n_init=3
        ).fit(X)
        return self

    def predict(self, cup_p: torch.Tensor, cup_q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Attractor pose for cup poses (N, 3), (N, 4): ``x_hat^p`` (N, 3), ``x_hat^o`` (N, 4)."""
        assert self.tpgmm is not None
        cp, cq = cup_p.double(), cup_q.double()
        if self.orientation == "quaternion":
            A, b = self.frames(cp, cq)
            mean, _ = self.tpgmm.predict(cp, A, b, in_dims=[0, 1, 2], out_dims=list(range(3, 10)))
            q = mean[:, 3:] / mean[:, 3:].norm(dim=-1, keepdim=True)
            return mean[:, :3], q
        # tangent: per query, the two frames' components carried to the tangent space at the cup
        mu, cov, w = self.tpgmm.means, self.tpgmm.covariances, self.tpgmm.weights  # (2, K, 9)
        n = cp.shape[0]
        R = quat_to_matrix(cq)  # (n, 3, 3)
        K = mu.shape[1]
        # cup frame -> world position, tangent at the cup (identity map of eta)
        A1 = torch.zeros(n, 9, 9, dtype=torch.float64)
        A1[:, :3, :3] = torch.eye(3) if self.input_frame == "world" else R
        A1[:, 3:6, 3:6] = R
        A1[:, 6:, 6:] = torch.eye(3)
        b1 = torch.cat(
            [torch.zeros_like(cp) if self.input_frame == "world" else cp, cp, torch.zeros_like(cp)], -1
        )
        m1 = (A1.unsqueeze(1) @ mu[0].unsqueeze(0).unsqueeze(-1)).squeeze(-1) + b1.unsqueeze(1)  # (n, K, 9)
        c1 = A1.unsqueeze(1) @ cov[0].unsqueeze(0) @ A1.unsqueeze(1).transpose(-1, -2)
        # base frame: orientation log at identity (world axes) -> tangent at the cup, frame axes
        qb = quat_exp(mu[1, :, 6:])  # (K, 4)
        eta_b = log_map(qb.unsqueeze(0).expand(n, K, 4), cq.unsqueeze(1).expand(n, K, 4), form="frame")
        A2 = torch.zeros(n, 9, 9, dtype=torch.float64)
        A2[:, :6, :6] = torch.eye(6)
        A2[:, 6:, 6:] = R.transpose(-1, -2)
        m2 = torch.cat([mu[1, :, :6].unsqueeze(0).expand(n, K, 6), eta_b], -1)
        c2 = A2.unsqueeze(1) @ cov[1].unsqueeze(0) @ A2.unsqueeze(1).transpose(-1, -2)
        fm, fc = product_of_gaussians(torch.stack([m1, m2]), torch.stack([c1, c2]))  # (n, K, 9)
        mean, _, _ = condition_mixture(torch.log(w), fm, fc, cp, [0, 1, 2], list(range(3, 9)))
        return mean[:, :3], exp_map(mean[:, 3:], cq, form="frame")


# ------------------------------------------------------------------------------------------ method
@dataclass(frozen=True)
class TrunkAttractorConfig:
    """Options of :class:`TrunkAttractorPolicy` (the ``method.params`` of the trunk experiments).

    :ivar task: ``"reach"`` (experiment 1) or ``"track"`` (experiment 2).
    :ivar orientation: ``"quaternion"`` (eq. 3-4) or ``"tangent"``.
    :ivar fusion: ``"components"`` (eq. 3) or ``"outputs"`` (reach; :class:`ReachModel`).
    :ivar n_components: K (seed 004: 3 for experiment 1).
    :ivar gains: ``"paper"`` (500 / 50 / 250 / 25) or ``"critical"`` (damping ratio 1).
    :ivar n_points: resampled points per demonstration (reach).
    :ivar reg_covar: covariance floor (relative to each dimension's variance).
    :ivar hold_time: after the reference ends, keep its last attractor this long [s] (reach).
    :ivar input_frame: tracking input rows (:class:`TrackModel`).
    :ivar seed: EM seed.
    """

    task: str = "reach"
    orientation: str = "quaternion"
    fusion: str = "components"
    n_components: int = 3
    gains: str = "paper"
    n_points: int = 100
    reg_covar: float = 1e-4
    hold_time: float = 1.5
    input_frame: str = "world"
    seed: int = 0

    def __post_init__(self) -> None:
        checks = {
            "task": ("reach", "track"),
            "orientation": ("quaternion", "tangent"),
            "fusion": ("components", "outputs"),
            "gains": ("paper", "critical"),
            "input_frame": ("world", "object"),
        }
        for name, allowed in checks.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {list(allowed)}, got {getattr(self, name)!r}")
        if self.n_components < 1:
            raise ValueError(f"n_components must be >= 1, got {self.n_components}")
        if self.n_points < 4:
            raise ValueError(f"n_points must be >= 4, got {self.n_points}")
        if not self.hold_time >= 0:
            raise ValueError(f"hold_time must be >= 0, got {self.hold_time}")

    @property
    def attractor_gains(self) -> AttractorGains:
        return AttractorGains() if self.gains == "paper" else AttractorGains.critically_damped()


def _jerk(p: np.ndarray, dt: float) -> float:
    """RMS jerk [m/s^3] of a sampled path (third finite difference)."""
    if len(p) < 4:
        return float("nan")
    j = np.diff(p, n=3, axis=0) / dt**3
    return float(np.sqrt((j**2).sum(-1).mean()))


class TrunkAttractorPolicy(Method):
    """Seed 004's method on the trunk envs (module docstring): attractor encoding, full-pose TP-GMM,
    GMR, eq. 1-2 integration, the env's task-space controller.

    :param params: :class:`TrunkAttractorConfig` fields.
    """

    name = "trunk_attractor"

    def __init__(self, name: str | None = None, **params: Any) -> None:
        self.cfg = TrunkAttractorConfig(**params)
        if name:
            self.name = name
        self.gains = self.cfg.attractor_gains
        self.model: ReachModel | TrackModel | None = None
        self._plan: dict[str, np.ndarray] | None = None
        self._k = 0
        self._episode: dict[str, list] = {}
        self._ctx: EpisodeContext | None = None
        self._demos_world: list[np.ndarray] = []

    def env_requirements(self) -> EnvRequirements:
        return EnvRequirements(action_mode="pose")

    # ------------------------------------------------------------------ learn
    def learn(self, env_factory, demonstrations, budget, callbacks=()):  # noqa: D401 - Method hook
        if demonstrations is None or len(demonstrations) == 0:
            raise ValueError("TrunkAttractorPolicy needs demonstrations (dataset.source must not be none)")
        d = list(demonstrations)
        ts = [x.timestamps.double() for x in d]
        ps = [x.ee_position.double() for x in d]
        qs = [x.ee_quaternion.double() for x in d]
        self._demos_world = [p.numpy() for p in ps]
        self._demo_quats = [q.numpy() for q in qs]
        c = self.cfg
        if c.task == "reach":
            fp = torch.stack(
                [torch.stack([x.initial_pose.position, x.goal_pose.position]) for x in d]
            ).double()
            fq = torch.stack(
                [torch.stack([x.initial_pose.quaternion, x.goal_pose.quaternion]) for x in d]
            ).double()
            self._demo_frames = (fp.numpy(), fq.numpy())
            self.model = ReachModel(
                n_components=c.n_components,
                orientation=c.orientation,  # type: ignore[arg-type]
                fusion=c.fusion,  # type: ignore[arg-type]
                n_points=c.n_points,
                reg_covar=c.reg_covar,
                seed=c.seed,
                gains=self.gains,
            ).fit(ts, ps, qs, fp, fq)
        else:
            for x in d:
                if "cup_position" not in x.extras or "cup_quaternion" not in x.extras:
                    raise ValueError(
                        "tracking demonstrations need extras['cup_position'] and ['cup_quaternion']"
                    )
            self._demo_cups = [x.extras["cup_position"].double().numpy() for x in d]
            self.model = TrackModel(
                n_components=c.n_components,
                orientation=c.orientation,  # type: ignore[arg-type]
                input_frame=c.input_frame,  # type: ignore[arg-type]
                reg_covar=c.reg_covar,
                seed=c.seed,
                gains=self.gains,
            ).fit(ts, ps, qs, [x.extras["cup_position"] for x in d], [x.extras["cup_quaternion"] for x in d])
        return []

    # ------------------------------------------------------------------ episodes
    def reset(self, context: EpisodeContext) -> None:
        if self.model is None:
            raise RuntimeError("TrunkAttractorPolicy.reset before learn")
        env = context.env
        self._ctx = context
        self._k = 0
        self._episode = {"p": [], "q": [], "ref_p": [], "t": []}
        dt = float(env.dt)
        p0, q0 = (torch.as_tensor(x, dtype=torch.float64) for x in env.ee_pose())
        if self.cfg.task == "reach":
            assert isinstance(self.model, ReachModel)
            fp = torch.as_tensor(np.stack([env.start_pose[0], env.goal_pose[0]]))
            fq = torch.as_tensor(np.stack([env.start_pose[1], env.goal_pose[1]]))
            n = int(round(self.model.duration / dt)) + 1
            _, ph, qh = self.model.predict(fp, fq, n)
            n_hold = int(round(self.cfg.hold_time / dt))
            ph = torch.cat([ph, ph[-1:].expand(n_hold, 3)])
            qh = torch.cat([qh, qh[-1:].expand(n_hold, 4)])
            p, q, v, w = integrate_attractors(ph, align_to(qh, q0), dt, p0, q0, gains=self.gains)
            self._plan = {
                "p": p.numpy(),
                "q": q.numpy(),
                "v": v.numpy(),
                "w": w.numpy(),
                "p_hat": ph.numpy(),
                "q_hat": qh.numpy(),
            }
            self._frames = (fp.numpy(), fq.numpy())
        else:
            self._state = (p0, q0, torch.zeros(3, dtype=torch.float64), torch.zeros(3, dtype=torch.float64))
            self._prev_attractor = None
            self._plan = None

    def act(self, observation: Observation) -> np.ndarray:
        env = self._ctx.env if self._ctx is not None else None
        if self.cfg.task == "reach":
            assert self._plan is not None
            k = min(self._k, len(self._plan["p"]) - 1)
            self._k += 1
            pl = self._plan
            self._episode["ref_p"].append(pl["p"][k])
            return np.concatenate([pl["p"][k], pl["q"][k], pl["v"][k], pl["w"][k]])
        assert isinstance(self.model, TrackModel) and env is not None
        cp, cq = env.cup_pose()
        ph, qh = self.model.predict(torch.as_tensor(cp)[None], torch.as_tensor(cq)[None])
        p, q, v, w = self._state
        qh = align_to(qh, q)
        prev = self._prev_attractor or (ph[0], qh[0])
        p1, q1, v1, w1 = integrate_attractors(
            ph, qh, float(env.dt), p, q, v, w, self.gains, p_hat0=prev[0], q_hat0=prev[1]
        )
        self._prev_attractor = (ph[0], qh[0])
        self._state = (p1[0], q1[0], v1[0], w1[0])
        self._episode["ref_p"].append(p1[0].numpy())
        self._k += 1
        return np.concatenate([p1[0].numpy(), q1[0].numpy(), v1[0].numpy(), w1[0].numpy()])

    @property
    def done(self) -> bool:
        return self.cfg.task == "reach" and self._plan is not None and self._k >= len(self._plan["p"])

    def observe(self, transition: Transition) -> None:
        obs = np.asarray(transition.next_observation.obs)
        self._episode["p"].append(obs[:3].copy())
        self._episode["q"].append(obs[3:7].copy())
        self._episode["t"].append(transition.next_observation.time_s)
        info = transition.next_observation.info
        self._last_info = info

    def episode_metrics(self) -> dict[str, float]:
        env = self._ctx.env if self._ctx is not None else None
        p = np.asarray(self._episode["p"]).reshape(-1, 3)
        dt = float(env.dt) if env is not None else 0.02
        out: dict[str, float] = {
            "jerk_rms": _jerk(p, dt),
            "reference_jerk_rms": _jerk(np.asarray(self._episode["ref_p"]).reshape(-1, 3), dt),
        }
        info = getattr(self, "_last_info", {})
        if self.cfg.task == "reach":
            out["final_position_error"] = float(info.get("position_error", float("nan")))
            out["final_orientation_error_deg"] = float(info.get("orientation_error_deg", float("nan")))
            out["time_s"] = float(info.get("time", float("nan")))
        else:
            errs = np.asarray(getattr(env, "tracking_errors", []) or [[np.nan, np.nan]])
            out["mean_position_error"] = float(errs[:, 0].mean())
            out["mean_orientation_error_deg"] = float(errs[:, 1].mean())
            out["max_position_error"] = float(errs[:, 0].max())
        return out

    def episode_trace(self) -> dict[str, Any]:
        env = self._ctx.env if self._ctx is not None else None
        out: dict[str, Any] = {
            "executed_q": np.asarray(self._episode["q"]).reshape(-1, 4),
            "executed_p": np.asarray(self._episode["p"]).reshape(-1, 3),
        }
        if self.cfg.task == "reach" and self._plan is not None:
            out["generated"] = self._plan["p"]
            out["attractor"] = self._plan["p_hat"]
            out["frames"] = self._frames
            assert isinstance(self.model, ReachModel)
            m, c, label = self.model.plotted_components(
                torch.as_tensor(self._frames[0]), torch.as_tensor(self._frames[1])
            )
            out["gaussians"] = (m.numpy(), c.numpy())
            out["gaussians_label"] = label
        elif env is not None:
            out["generated"] = np.asarray(self._episode["ref_p"]).reshape(-1, 3)
            out["cup"] = (env.cup_trajectory[1].copy(), env.cup_trajectory[2].copy())
            out["tracking_errors"] = np.asarray(env.tracking_errors)
        return out

    def component_views(self):
        """Frame-local position Gaussians for the runner's ``gaussians.png``."""
        from lfd_torch.eval.plots import ComponentView

        if self.model is None or self.model.tpgmm is None:
            return []
        tp, X = self.model.tpgmm, self.model.X_frames
        lo = 1 if self.cfg.task == "reach" else 3
        views = []
        for j, name in enumerate(self.model.frame_names):
            demos = [X[j, m, :, lo : lo + 3] for m in range(X.shape[1])]
            views.append(
                ComponentView(
                    f"{self.cfg.orientation} / {name} frame",
                    tp.means[j, :, lo : lo + 3],
                    tp.covariances[j, :, lo : lo + 3, lo : lo + 3],
                    demos,
                )
            )
        return views

    def run_plots(self, output_dir: Path, traces: Mapping[str, Sequence[Any]]) -> list[Path]:
        from lfd_torch.policies.attractor_plots import (
            plot_reach_figure,
            plot_track_figure,
            plot_tracking_errors,
        )

        files = []
        for cond, trs in traces.items():
            data = [t.data for t in trs]
            if not data:
                continue
            if self.cfg.task == "reach":
                files.append(
                    plot_reach_figure(
                        self, data, output_dir / f"fig2_{cond}.png", title=f"{self.name}: {cond}"
                    )
                )
            else:
                files.append(
                    plot_track_figure(
                        self, data, output_dir / f"fig3_{cond}.png", title=f"{self.name}: {cond}"
                    )
                )
                files.append(
                    plot_tracking_errors(
                        data, output_dir / f"tracking_error_{cond}.png", title=f"{self.name}: {cond}"
                    )
                )
        return files

    def run_extensions(self) -> dict[str, Any]:
        g = self.gains
        return {
            "config": asdict(self.cfg),
            "gains": asdict(g),
            "damping_ratio_position": g.position_damping_ratio,
            "damping_ratio_orientation": g.orientation_damping_ratio,
        }
