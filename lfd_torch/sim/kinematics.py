"""Batched, differentiable Panda kinematics in torch (pytorch-kinematics), built from the same MJCF.

The chain is built with ``pytorch_kinematics.build_chain_from_mjcf`` from
:func:`lfd_torch.sim.robot.build_scene_xml` (or any scene XML containing the Panda), rooted at the
world body, so poses and Jacobians are in world coordinates exactly like MuJoCo's ``site_xpos`` /
``site_xmat`` / ``mj_jacSite`` (parity test: ``tests/sim/test_kinematics.py``). Use it where batching or
gradients help (IK of task frames to joint start states, frame transforms, losses through
kinematics); inside the 1 kHz control loop use MuJoCo's functions instead.

Conventions: quaternions (w, x, y, z); Jacobian rows ``[v; w]`` (linear first) in world axes, for
the velocity of the end frame's origin. Default dtype float64 (``chain.to(dtype=torch.float64)``).
"""

from __future__ import annotations

import pytorch_kinematics as pk
import torch

from lfd_torch.geometry.quaternion import matrix_to_quat, rotation_error
from lfd_torch.sim.robot.panda import EE_SITE, JOINT_LOWER, JOINT_NAMES, JOINT_UPPER, Q_HOME, build_scene_xml

__all__ = ["PandaKinematics"]


class PandaKinematics:
    """Forward kinematics, geometric Jacobian and batched damped-least-squares IK of a Panda frame.

    :param mjcf: scene MJCF text holding the Panda (default: the bare robot, base at the origin).
        Pass the task's XML so that its ``base_pos`` / ``base_quat`` are respected.
    :param end_frame: a site or body name at the end of the serial chain (default ``ee_site``).
    :param dtype: torch dtype (default float64).
    :param device: torch device.
    """

    def __init__(
        self,
        mjcf: str | None = None,
        end_frame: str = EE_SITE,
        *,
        dtype: torch.dtype = torch.float64,
        device: str | torch.device = "cpu",
    ) -> None:
        xml = build_scene_xml() if mjcf is None else mjcf
        # Build in float64 so the link offsets keep MuJoCo's double precision, then cast.
        old_default = torch.get_default_dtype()
        torch.set_default_dtype(torch.float64)
        try:
            full = pk.build_chain_from_mjcf(xml)
            chain = pk.SerialChain(full, end_frame)
        except (KeyError, ValueError, AttributeError) as err:  # unknown frame names surface as these
            raise ValueError(f"could not build a serial chain to {end_frame!r} from the MJCF: {err}") from err
        finally:
            torch.set_default_dtype(old_default)
        self.chain = chain.to(dtype=dtype, device=device)
        names = self.chain.get_joint_parameter_names()
        if tuple(names) != JOINT_NAMES:
            raise ValueError(f"expected the Panda joints {JOINT_NAMES} on the chain, got {names}")
        self.dtype = dtype
        self.device = torch.device(device)
        self.end_frame = end_frame
        self.lower = torch.as_tensor(JOINT_LOWER, dtype=dtype, device=self.device)
        self.upper = torch.as_tensor(JOINT_UPPER, dtype=dtype, device=self.device)
        self.q_home = torch.as_tensor(Q_HOME, dtype=dtype, device=self.device)

    def _check_q(self, q: torch.Tensor) -> torch.Tensor:
        if not isinstance(q, torch.Tensor):
            q = torch.as_tensor(q)
        if q.shape[-1] != 7:
            raise ValueError(f"joint tensor must have a trailing dimension 7, got shape {tuple(q.shape)}")
        return q.to(dtype=self.dtype, device=self.device)

    def forward_matrix(self, q: torch.Tensor) -> torch.Tensor:
        """Homogeneous transforms of the end frame, (..., 4, 4), for joint angles q (..., 7)."""
        q = self._check_q(q)
        batch = q.shape[:-1]
        m = self.chain.forward_kinematics(q.reshape(-1, 7)).get_matrix()
        return m.reshape(*batch, 4, 4)

    def forward(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """End-frame position (..., 3) [m] and quaternion (..., 4) (w, x, y, z; w >= 0), world frame."""
        m = self.forward_matrix(q)
        return m[..., :3, 3], matrix_to_quat(m[..., :3, :3], validate=False)

    def jacobian(self, q: torch.Tensor) -> torch.Tensor:
        """Geometric Jacobian ``[J_v; J_w]`` (..., 6, 7) in world axes at the end-frame origin."""
        q = self._check_q(q)
        batch = q.shape[:-1]
        j = self.chain.jacobian(q.reshape(-1, 7))
        return j.reshape(*batch, 6, 7)

    def _dls(
        self,
        pos: torch.Tensor,
        quat: torch.Tensor,
        q: torch.Tensor,
        q_post: torch.Tensor,
        iters: int,
        damping: float,
        posture_gain: float,
        pos_tol: float,
        rot_tol: float,
        max_step: float,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """DLS iterations from ``q`` (B, 7); returns ``(q, pos_error, rot_error)``."""
        b = q.shape[0]
        eye6 = torch.eye(6, dtype=self.dtype, device=self.device)
        eye7 = torch.eye(7, dtype=self.dtype, device=self.device)
        for _ in range(iters):
            p, qq = self.forward(q)
            e = torch.cat([pos - p, rotation_error(quat, qq)], dim=-1)
            done = (e[:, :3].norm(dim=-1) <= pos_tol) & (e[:, 3:].norm(dim=-1) <= rot_tol)
            if bool(done.all()):
                break
            j = self.jacobian(q)
            jjt = j @ j.transpose(-1, -2) + (damping**2) * eye6
            jpinv = j.transpose(-1, -2) @ torch.linalg.solve(jjt, eye6.expand(b, 6, 6))
            dq = (jpinv @ e.unsqueeze(-1)).squeeze(-1)
            dq = dq + ((eye7 - jpinv @ j) @ (posture_gain * (q_post - q)).unsqueeze(-1)).squeeze(-1)
            scale = (max_step / dq.abs().amax(dim=-1, keepdim=True).clamp_min(1e-12)).clamp(max=1.0)
            dq = torch.where(done.unsqueeze(-1), torch.zeros_like(dq), dq * scale)
            q = torch.minimum(torch.maximum(q + dq, self.lower), self.upper)
        p, qq = self.forward(q)
        return q, (pos - p).norm(dim=-1), rotation_error(quat, qq).norm(dim=-1)

    def inverse_kinematics(
        self,
        pos: torch.Tensor,
        quat: torch.Tensor,
        q_init: torch.Tensor | None = None,
        *,
        iters: int = 100,
        damping: float = 1e-3,
        posture_gain: float = 0.05,
        pos_tol: float = 1e-5,
        rot_tol: float = 1e-4,
        max_step: float = 0.3,
        restarts: int = 3,
        seed: int = 0,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Batched damped-least-squares IK (no gradients through the iterations).

        ``dq = J^T (J J^T + lambda^2 I)^-1 e + (I - J^+ J) k (q_init - q)``, joint limits by clamping,
        ``e = [p_d - p; rotvec(q_d * conj(q))]``. Members that miss the tolerance are restarted from
        seeded random configurations (``restarts`` times); the best solution per member is returned.

        :param pos: target positions (B, 3) [m]. :param quat: target quaternions (B, 4) (w, x, y, z).
        :param q_init: start (B, 7) or (7,); default :data:`Q_HOME`; also the posture target.
        :returns: ``(q (B, 7), success (B,) bool, pos_error (B,) [m], rot_error (B,) [rad])``.
        """
        pos = torch.as_tensor(pos, dtype=self.dtype, device=self.device)
        quat = torch.as_tensor(quat, dtype=self.dtype, device=self.device)
        if pos.ndim != 2 or pos.shape[-1] != 3 or quat.shape != (pos.shape[0], 4):
            raise ValueError(f"need pos (B, 3) and quat (B, 4), got {tuple(pos.shape)}, {tuple(quat.shape)}")
        if not (torch.isfinite(pos).all() and torch.isfinite(quat).all()):
            raise ValueError("IK targets must be finite")
        quat = quat / quat.norm(dim=-1, keepdim=True)
        b = pos.shape[0]
        q0 = self.q_home if q_init is None else self._check_q(q_init)
        q0 = q0.expand(b, 7).clone()
        gen = torch.Generator(device="cpu").manual_seed(seed)
        args = (iters, damping, posture_gain, pos_tol, rot_tol, max_step)
        with torch.no_grad():
            q, pe, re = self._dls(pos, quat, q0.clone(), q0, *args)
            for _ in range(restarts):
                bad = ~((pe <= pos_tol) & (re <= rot_tol))
                if not bool(bad.any()):
                    break
                idx = bad.nonzero().squeeze(-1)
                u = torch.rand(idx.numel(), 7, generator=gen, dtype=self.dtype).to(self.device)
                start = self.lower + 0.05 + u * (self.upper - self.lower - 0.1)
                q2, pe2, re2 = self._dls(pos[idx], quat[idx], start, q0[idx], *args)
                better = (pe2 + 0.1 * re2) < (pe[idx] + 0.1 * re[idx])
                sel = idx[better]
                q[sel], pe[sel], re[sel] = q2[better], pe2[better], re2[better]
        return q, (pe <= pos_tol) & (re <= rot_tol), pe, re
