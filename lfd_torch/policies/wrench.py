r"""Wrench policy: GMR of the wrench given the position in the goal frame (seed 000 eq. 8), and its band.

**Model.** Each demo's position and wrench are expressed in its goal frame: ``x = R^T (p - o)``,
``w' = [R^T f, R^T m]``; a GMM on ``[x, w']`` (K fixed or by BIC) gives by GMR ``w'_hat(x)`` and its
covariance, rotated back to the world, ``w_hat = blockdiag(R, R) w'_hat`` (so a rotated goal rotates
the expected contact wrench with it). Queried at the *measured* position it is the controller's
feed-forward term and the centre of the safety band.

**Band.** Seed 000 stops "once any one dimension of the external wrench exceeds
``[w_hat - beta |lambda|, w_hat + beta |lambda|]``", which compares forces with variances and mixes N with
N m. We implement it as a per-axis test in the eigenbasis of the predicted covariance:

``|v_i^T (w_measured - w_hat)| <= beta sqrt(lambda_i)`` for all ``i``,

with ``(lambda_i, v_i)`` the eigenpairs of ``Sigma_hat + diag(sigma_f^2 I3, sigma_m^2 I3)`` (the noise
floor keeps the band open where the demos agree exactly, e.g. zero wrench in free space).
``blocks="force_torque"`` (default) decomposes the force and the moment blocks separately (cross
covariances dropped) so that no eigenvector mixes units; ``blocks="full"`` uses the 6x6 matrix.
The covariance is GMR's ``"exact"`` mixture covariance by default (it includes the spread between
components, wide where the demos disagree about *when* contact starts) or the paper's ``"sum_h2"``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch
from scipy.linalg.lapack import dsyevd
from torch import Tensor

from lfd_torch.data import Pose
from lfd_torch.geometry import quat_to_matrix
from lfd_torch.mixtures import GMM
from lfd_torch.mixtures.gmr import condition_prepared
from lfd_torch.mixtures.gmr_np import PointConditioner, condition_point
from lfd_torch.policies.config import ModelSelectionConfig
from lfd_torch.policies.fitting import demo_groups, fit_mixture
from lfd_torch.policies.frames import to_f64_pose

__all__ = ["WrenchModel", "BandCheck", "BandCheckNP", "wrench_band", "wrench_band_np"]

#: the GMM's input (goal-frame position) and output (goal-frame wrench) dimensions
IN_DIMS, OUT_DIMS = [0, 1, 2], list(range(3, 9))


def _block_rotation(r: Tensor) -> Tensor:
    out = r.new_zeros(6, 6)
    out[:3, :3] = r
    out[3:, 3:] = r
    return out


class WrenchModel:
    """GMR of the wrench given the goal-frame position (module docstring).

    After :meth:`fit`: ``gmm`` (a :class:`~lfd_torch.mixtures.GMM` on 9 dimensions).
    """

    def __init__(self, selection: ModelSelectionConfig) -> None:
        self.selection_config = selection
        self.gmm: GMM | None = None

    def fit(self, positions: Tensor, wrench: Tensor, goals: Sequence[Pose]) -> WrenchModel:
        """:param positions: ``(M, N, 3)``; :param wrench: ``(M, N, 6)``; :param goals: ``M`` goal poses."""
        m = positions.shape[0]
        if len(goals) != m or wrench.shape[:2] != positions.shape[:2] or wrench.shape[-1] != 6:
            raise ValueError("need one goal per demo, positions (M, N, 3) and wrench (M, N, 6)")
        rows = []
        for i, g in enumerate(goals):
            g = to_f64_pose(g)
            r = quat_to_matrix(g.quaternion)
            w = wrench[i].to(torch.float64)
            rows.append(torch.cat([g.to_local(positions[i]), w[:, :3] @ r, w[:, 3:] @ r], dim=-1))
        data = torch.cat(rows)
        sel = self.selection_config
        gmm, _ = fit_mixture(data, sel, demo_groups([int(r.shape[0]) for r in rows], data.device))
        assert isinstance(gmm, GMM)
        self.gmm = gmm
        self._goal_cache: tuple[Tensor, Tensor, Tensor, Tensor, Tensor] | None = None
        self._conditioner = gmm.conditioner(IN_DIMS, OUT_DIMS)  # per-component factorisations, once
        self._point_conditioner = PointConditioner.from_conditioner(self._conditioner)  # their numpy copy
        return self

    def goal_terms(self, goal: Pose) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """``(origin (3,), R (3, 3), B = blockdiag(R, R) (6, 6), B^T (a view))`` of a goal, cached for
        the last goal (the controller queries one goal at every command; :meth:`predict_point` takes
        them directly)."""
        g = to_f64_pose(goal)
        c = self._goal_cache
        if c is not None and torch.equal(c[0], g.position) and torch.equal(c[1], g.quaternion):
            return c[0], c[2], c[3], c[4]
        r = quat_to_matrix(g.quaternion)
        big = _block_rotation(r)
        self._goal_cache = (g.position.clone(), g.quaternion.clone(), r, big, big.T)
        return g.position, r, big, big.T

    def goal_terms_np(self, goal: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`goal_terms` as float64 numpy arrays ``(origin (3,), R (3, 3), B (6, 6), B^T)`` for
        :meth:`predict_point_np` (made once per plan by the controller)."""
        return tuple(
            np.ascontiguousarray(t.detach().to("cpu", torch.float64).numpy()) for t in self.goal_terms(goal)
        )  # type: ignore[return-value]

    def _model(self) -> GMM:
        if self.gmm is None:
            raise RuntimeError("WrenchModel is not fitted: call fit() first")
        return self.gmm

    @property
    def n_components(self) -> int:
        return self._model().n_components

    def predict(self, positions: Tensor, goal: Pose, covariance: str = "exact") -> tuple[Tensor, Tensor]:
        """Wrench GMR at world ``positions (T, 3)`` (eq. 8).

        :return: mean ``(T, 6)`` and covariance ``(T, 6, 6)``, world axes (module convention).
        """
        origin, r, big, _ = self.goal_terms(goal)
        x = (positions.to(torch.float64).reshape(-1, 3) - origin) @ r
        mean, cov = self._model().predict(x, in_dims=IN_DIMS, out_dims=OUT_DIMS, covariance=covariance)  # type: ignore[arg-type, misc]
        return mean @ big.T, big @ cov @ big.T

    def predict_point(
        self, position: Tensor, goal_terms: tuple[Tensor, Tensor, Tensor, Tensor], covariance: str = "exact"
    ) -> tuple[Tensor, Tensor]:
        """:meth:`predict` at one float64 world position ``(3,)`` for the controller's per-command query,
        from the factorisations cached at fit (:meth:`GMM.conditioner`) and the goal's
        :meth:`goal_terms`: the same operations on the same operands as :meth:`predict`, so the same
        result bit for bit, without per-query validation or factorisation.

        :return: mean ``(1, 6)`` and covariance ``(1, 6, 6)``, world axes.
        """
        origin, r, big, big_t = goal_terms
        x = (position.reshape(-1, 3) - origin) @ r
        mean, cov, _ = condition_prepared(self._conditioner, x, covariance)  # type: ignore[arg-type]
        return mean @ big_t, big @ cov @ big_t

    def predict_point_np(
        self,
        position: np.ndarray,
        goal_terms: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        covariance: str = "exact",
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict_point` in numpy float64, the controller's per-command query: world position
        ``(3,)`` and :meth:`goal_terms_np` in, mean ``(6,)`` and covariance ``(6, 6)`` (world axes)
        out, by :func:`lfd_torch.mixtures.gmr_np.condition_point` on the numpy copy of the same
        factorisations (equal to :meth:`predict_point` to ~1e-14 relative, not bit for bit:
        ``tests/policies/test_command_cache.py``). No validation of ``position``."""
        if self.gmm is None:
            raise RuntimeError("WrenchModel is not fitted: call fit() first")
        origin, r, big, big_t = goal_terms
        mean, cov = condition_point(self._point_conditioner, (position - origin) @ r, covariance)  # type: ignore[arg-type]
        return mean @ big_t, big @ cov @ big_t


@dataclass
class BandCheck:
    """Result of :func:`wrench_band` for ``(...)`` queries.

    :ivar inside: ``(...)`` bool, every axis within the band.
    :ivar ratio: ``(..., 6)`` ``|v_i^T d| / (beta sqrt(lambda_i))`` (> 1 = outside on that axis).
    :ivar eigenvalues: ``(..., 6)`` the floored covariance's eigenvalues (force block first for
        ``"force_torque"``).
    """

    inside: Tensor
    ratio: Tensor
    eigenvalues: Tensor

    @property
    def max_ratio(self) -> Tensor:
        return self.ratio.amax(-1)


class BandCheckNP(NamedTuple):
    """Result of :func:`wrench_band_np` (numpy), the fields of :class:`BandCheck`: ``inside (...)``
    bool, ``ratio (..., 6)``, ``eigenvalues (..., 6)``."""

    inside: np.ndarray
    ratio: np.ndarray
    eigenvalues: np.ndarray

    @property
    def max_ratio(self) -> np.ndarray:
        return self.ratio.max(-1)


@functools.lru_cache(maxsize=32)
def _noise_floor(force_noise: float, torque_noise: float, device: torch.device) -> Tensor:
    """``diag(sigma_f^2 I3, sigma_m^2 I3)`` (6, 6) float64, built once per noise setting (added to
    every band query's covariance; broadcasts over leading dimensions)."""
    floor = torch.tensor([force_noise**2] * 3 + [torque_noise**2] * 3, dtype=torch.float64, device=device)
    return torch.diag(floor)


def wrench_band(
    measured: Tensor,
    predicted: Tensor,
    covariance: Tensor,
    beta: float = 3.0,
    force_noise: float = 1.0,
    torque_noise: float = 0.1,
    blocks: str = "force_torque",
) -> BandCheck:
    """The eigenbasis band test of the module docstring.

    :param measured: ``(..., 6)`` measured wrench.  :param predicted: ``(..., 6)`` GMR mean.
    :param covariance: ``(..., 6, 6)`` GMR covariance.
    :param beta: width in standard deviations (> 0).
    :param force_noise / torque_noise: noise floor std [N] / [N m] (>= 0; both 0 needs a PD covariance).
    :param blocks: ``"force_torque"`` or ``"full"``.
    """
    if not beta > 0:
        raise ValueError(f"beta must be > 0, got {beta}")
    if force_noise < 0 or torque_noise < 0:
        raise ValueError("noise floors must be >= 0")
    d = (measured.to(torch.float64) - predicted.to(torch.float64)).unsqueeze(-1)
    c = covariance.to(torch.float64) + _noise_floor(
        float(force_noise), float(torque_noise), covariance.device
    )
    if blocks == "force_torque":
        lf, vf = torch.linalg.eigh(c[..., :3, :3])
        lt, vt = torch.linalg.eigh(c[..., 3:, 3:])
        proj = torch.cat([(vf.transpose(-1, -2) @ d[..., :3, :]), (vt.transpose(-1, -2) @ d[..., 3:, :])], -2)
        lam = torch.cat([lf, lt], dim=-1)
    elif blocks == "full":
        lam, v = torch.linalg.eigh(c)
        proj = v.transpose(-1, -2) @ d
    else:
        raise ValueError(f"blocks must be 'force_torque' or 'full', got {blocks!r}")
    lam = lam.clamp_min(torch.finfo(torch.float64).tiny)
    ratio = proj.squeeze(-1).abs() / (beta * lam.sqrt())
    return BandCheck((ratio <= 1.0).all(-1), ratio, lam)


#: index arrays of the force and the moment 3x3 diagonal blocks of a 6x6 matrix: ``c[..., R, C]`` is
#: ``(..., 2, 3, 3)``
_BLOCK_ROWS = np.array([0, 3])[:, None, None] + np.arange(3)[None, :, None]
_BLOCK_COLS = np.array([0, 3])[:, None, None] + np.arange(3)[None, None, :]


@functools.lru_cache(maxsize=32)
def _noise_floor_np(force_noise: float, torque_noise: float) -> np.ndarray:
    """:func:`_noise_floor` as a read-only numpy array (6, 6), for :func:`wrench_band_np`."""
    floor = np.diag(np.array([force_noise**2] * 3 + [torque_noise**2] * 3, dtype=np.float64))
    floor.flags.writeable = False
    return floor


def wrench_band_np(
    measured: np.ndarray,
    predicted: np.ndarray,
    covariance: np.ndarray,
    beta: float = 3.0,
    force_noise: float = 1.0,
    torque_noise: float = 0.1,
    blocks: str = "force_torque",
) -> BandCheckNP:
    """:func:`wrench_band` in numpy float64 (the controller's per-command check; the same test, the
    same arguments, ``(...)`` leading dimensions): ``|v_i^T (measured - predicted)| <= beta
    sqrt(lambda_i)`` in the eigenbasis of ``covariance + diag(sigma_f^2 I3, sigma_m^2 I3)`` (its force
    and moment blocks separately for ``"force_torque"``). Equal to :func:`wrench_band` to ~1e-14
    (LAPACK's ``dsyevd`` through scipy for one query, ``numpy.linalg.eigh`` for a batch, against
    ``torch.linalg.eigh``; tested).

    :param measured: ``(..., 6)``.  :param predicted: ``(..., 6)``.  :param covariance: ``(..., 6, 6)``.
    """
    if not beta > 0:
        raise ValueError(f"beta must be > 0, got {beta}")
    if force_noise < 0 or torque_noise < 0:
        raise ValueError("noise floors must be >= 0")
    d = np.asarray(measured, dtype=np.float64) - np.asarray(predicted, dtype=np.float64)
    c = np.asarray(covariance, dtype=np.float64) + _noise_floor_np(float(force_noise), float(torque_noise))
    lead = c.shape[:-2]
    if blocks == "force_torque" and not lead:
        # one query (the controller's): LAPACK's dsyevd on each 3x3 block directly (numpy.linalg.eigh
        # calls the same routine, through ~5 us of wrapper per call here)
        lam_f, v_f, info_f = dsyevd(c[:3, :3])
        lam_t, v_t, info_t = dsyevd(c[3:, 3:])
        if info_f or info_t:
            raise np.linalg.LinAlgError(f"dsyevd did not converge (info {info_f}, {info_t})")
        proj = np.concatenate((d[:3] @ v_f, d[3:] @ v_t))  # entry j: v_j^T d of the block
        lam = np.concatenate((lam_f, lam_t))
    elif blocks == "force_torque":
        # the two diagonal 3x3 blocks as (..., 2, 3, 3), decomposed in one call; row j of
        # d_block^T V is v_j^T d_block
        lam, v = np.linalg.eigh(c[..., _BLOCK_ROWS, _BLOCK_COLS])
        proj = (d.reshape(*lead, 2, 1, 3) @ v).reshape(*lead, 6)
        lam = lam.reshape(*lead, 6)
    elif blocks == "full":
        lam, v = np.linalg.eigh(c)
        proj = (d[..., None, :] @ v)[..., 0, :]
    else:
        raise ValueError(f"blocks must be 'force_torque' or 'full', got {blocks!r}")
    lam = np.maximum(lam, np.finfo(np.float64).tiny)
    ratio = np.abs(proj) / (beta * np.sqrt(lam))
    return BandCheckNP((ratio <= 1.0).all(-1), ratio, lam)
