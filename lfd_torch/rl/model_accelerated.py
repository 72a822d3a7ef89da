"""Model-accelerated SAC (seed 003 sec. 4.2-4.4, Algorithm 1) on :class:`lfd_torch.rl.sac.SAC`.

:class:`ModelAcceleratedSAC` subclasses the project's SB3 SAC (whose ``train()`` is SB3's update split
into hooks) and overrides three things, nothing else:

* :meth:`ModelAcceleratedSAC.train` -- before each round of ``gradient_steps`` real updates (SB3 calls
  it after every training episode: Algorithm 1 lines 5-7) the GP dynamics model
  (:class:`lfd_torch.gp.DynamicsGP`, ``(s, a) -> s' - s``, 12 -> 7) is refitted on the latest
  ``gp_window`` (400, sec. 5.1; the paper gives the number, not which ones: we take the latest) real
  transitions of the replay buffer, warm-started from the previous fit. Replay observations are the
  env's units (float64) -- or, with ``SACConfig.observation_scale`` (the ``sac_scaled`` setting),
  the env's units times that scale, which is divided out again -- and stored actions are SB3's scaled
  ``[-1, 1]`` actions, unscaled to the env's desired wrench (N, Nm) before they reach the GP or the
  reward.
* :meth:`ModelAcceleratedSAC.critic_target_values` -- the lambda-return (eq. 29) of the n-step targets
  (eq. 28), ``n = horizon`` (4), ``lambda = lam`` (0.8). The ``i = 0`` term is the stored real
  transition ``(s_t, a_t, r_t, s_t+1, d_t)`` (so ``y^0`` is plain SAC's TD(0) target); from ``s_t+1`` on
  the actions are sampled from the current policy and the successor states are the GP's predictive
  mean (eq. 26); rewards are the task's reward (eq. 8-9, :class:`PegReward`) of the predicted states;
  the bootstrap is the minimum of the two target critics; entropy terms ``-alpha gamma log pi`` as in
  eq. 28. ``horizon = 0`` is exactly plain SAC's target (the parent's code is called).
* :meth:`ModelAcceleratedSAC.after_gradient_step` -- after each real update, ``imagination`` (N = 3)
  updates on virtual transitions (Algorithm 1 lines 11-16): for the states ``s_i`` of the real batch,
  new actions ``a'_i`` from the current policy, successor state from the GP, reward and termination
  from :class:`PegReward`; each virtual batch gets a full SAC update (critics, actor, entropy
  coefficient, target critics) whose critic target is again the lambda-return (line 14) with the
  virtual transition as its ``i = 0`` term. Virtual transitions are never stored in the replay buffer.
  ``imagined_update='critic'`` (a documented variant, not Algorithm 1) steps only the critics there, so
  the actor and the entropy coefficient are updated once per real update, as in plain SAC.

Termination inside a model rollout and masking: a predicted state that is terminal under the task's
rule (:meth:`PegReward.terminal`: depth reached, ``p_z >= H``, or the force / moment outside the
limits) ends the rollout at that transition: its reward includes ``r_end`` and every later term is
masked out -- the entropy term of the next action, all later rewards and the bootstrap. With
``m_0 = 1`` and ``m_{i+1} = m_i (1 - d_i)`` (``d_0`` the stored done flag, ``d_i`` for ``i >= 1`` the
model's termination of the ``i``-th predicted transition),

``y^k = sum_{i=0}^{k} gamma^i m_i [r_i - alpha gamma m_{i+1} log pi(a_{i+1} | s_{i+1})]
+ gamma^{k+1} m_{k+1} min_j Q'_j(s_{k+1}, a_{k+1})``,

which for ``k = 0`` is SB3's ``r + gamma (1 - d) (min Q' - alpha log pi)``. The batch keeps being
propagated after a termination (one batched GP call per step); the masked entries get weight 0
(``torch.where``, so nothing non-finite can leak in). Time limits (truncation, N_max = 60) are not
modelled: the state has no clock, and SB3 stores a timeout as not done.

The envelope failure (``left_workspace``: the *commanded* pose leaves the safety region) is not a
function of the state, so the model cannot predict it; its ``r_end = -1`` reaches the critics only
through the real ``i = 0`` terms. The state's moment has no ``m_z``: the model's moment check is on
``|(m_x, m_y)|``. Each predicted state is made consistent with eq. 6 before use: ``p_z`` clipped to
``[0, H]`` and ``Delta p_z = p_z' - p_z`` (the GP's own prediction of ``Delta p_z`` is replaced; on
real transitions this identity holds exactly).

Counters: :attr:`ModelAcceleratedSAC.n_real_updates` / :attr:`~ModelAcceleratedSAC.n_imagined_updates`
(totals), per round in :attr:`~ModelAcceleratedSAC.round_log` (with the wall-time split GP refit /
real updates / imagined updates and the GP's fit figures) and in SB3's logger (``train/real_updates``,
``train/imagined_updates``, ``train/gp_fit_s``, ...). The imagined updates' losses go to
:attr:`~ModelAcceleratedSAC.imagined_history`; :attr:`~lfd_torch.rl.sac.SAC.update_history` keeps the
real updates' (Fig. 7).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import polyak_update

from lfd_torch.gp import DynamicsGP
from lfd_torch.rl.agent import config_from_mapping
from lfd_torch.rl.checkpoint import load_checkpoint, save_checkpoint
from lfd_torch.rl.sac import SAC, UPDATE_KEYS, SACAgent, SACConfig, ScaledObservation

__all__ = ["ModelAccelerationConfig", "ModelAcceleratedSAC", "PegReward", "SACGPAgent", "lambda_return"]


@dataclass(frozen=True)
class PegReward:
    """Seed 003's reward (eq. 8-9) and termination as functions of the state ``[f, m_x, m_y, p_z, dp_z]``
    (eq. 6), batched in torch, for predicted states.

    ``r = -1/N_max + (p_z' - p_z) / H + r_end``, ``r_end = +1`` when ``p_z' >= H``, ``-1`` when
    ``|f'| > force_limit`` or ``|(m_x', m_y')| > torque_limit``, else 0. On the env's own transitions
    this equals the env's reward except where the env ends an episode for a reason the state does not
    show (``left_workspace``, physics instability; a test checks it on recorded episodes).

    :param n_max: N_max (steps per episode); :param goal_depth: H [m];
    :param force_limit: [N]; :param torque_limit: [Nm].
    """

    n_max: int = 60
    goal_depth: float = 0.030
    force_limit: float = 70.0
    torque_limit: float = 4.0

    @classmethod
    def from_env(cls, env: Any) -> PegReward:
        """The constants of a :class:`~lfd_torch.sim.tasks.PegInHoleEnv` (or a wrapper of one)."""
        u = getattr(env, "unwrapped", env)
        return cls(
            n_max=int(u.n_max),
            goal_depth=float(u.goal_depth),
            force_limit=float(u.cfg.force_limit),
            torque_limit=float(u.cfg.torque_limit),
        )

    def consistent(self, s: torch.Tensor, s_next: torch.Tensor) -> torch.Tensor:
        """``s_next`` (B, 7) with ``p_z`` clipped to ``[0, H]`` and ``Delta p_z = p_z' - p_z`` (eq. 6)."""
        pz = s_next[..., 5].clamp(0.0, self.goal_depth)
        return torch.cat([s_next[..., :5], pz.unsqueeze(-1), (pz - s[..., 5]).unsqueeze(-1)], dim=-1)

    def terminal(self, s_next: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(success, failure)`` (B,) bool of states (B, 7)."""
        success = s_next[..., 5] >= self.goal_depth
        force = torch.linalg.vector_norm(s_next[..., :3], dim=-1) > self.force_limit
        moment = torch.linalg.vector_norm(s_next[..., 3:5], dim=-1) > self.torque_limit
        return success, (force | moment) & ~success

    def __call__(
        self, s: torch.Tensor, a: torch.Tensor, s_next: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Reward (B,) and termination (B,) bool of transitions ``s`` (B, 7) -> ``s_next`` (B, 7) (``a``
        unused: eq. 8 depends on the states only)."""
        success, failure = self.terminal(s_next)
        r = -1.0 / self.n_max + (s_next[..., 5] - s[..., 5]) / self.goal_depth
        r = r + success.to(r.dtype) - failure.to(r.dtype)
        return r, success | failure


def lambda_return(
    rewards: torch.Tensor,
    dones: torch.Tensor,
    log_probs: torch.Tensor,
    q_next: torch.Tensor,
    gamma: float,
    alpha: torch.Tensor | float,
    lam: float,
) -> torch.Tensor:
    """Seed 003 eq. 28-29 with termination masks (see the module docstring), batched.

    :param rewards: ``r_t+i`` (B, n+1) (column 0 the real transition's reward).
    :param dones: ``d_t+i`` (B, n+1), 1 where transition ``i`` ends the episode (real or predicted).
    :param log_probs: ``log pi(a_t+i+1 | s_t+i+1)`` (B, n+1) of the policy's actions in the successor states.
    :param q_next: ``min_j Q'_j(s_t+i+1, a_t+i+1)`` (B, n+1).
    :param gamma: discount; :param alpha: entropy coefficient (scalar or (B, 1)); :param lam: lambda.
    :returns: ``y^lambda`` (B, 1).
    """
    n = rewards.shape[1] - 1
    alive = torch.cumprod(1.0 - dones, dim=1)  # m_{i+1}, i = 0..n
    m = torch.cat([torch.ones_like(alive[:, :1]), alive[:, :-1]], dim=1)  # m_i
    disc = gamma ** torch.arange(n + 1, dtype=rewards.dtype, device=rewards.device)  # gamma^i
    ent = torch.where(alive > 0, alpha * gamma * log_probs, torch.zeros_like(log_probs))
    step = torch.where(m > 0, disc * (rewards - ent), torch.zeros_like(rewards))
    boot = torch.where(alive > 0, gamma * disc * q_next, torch.zeros_like(q_next))
    y = torch.cumsum(step, dim=1) + boot  # y^k, k = 0..n, (B, n+1)
    w = torch.tensor([(1 - lam) * lam**k for k in range(n)] + [lam**n], dtype=y.dtype, device=y.device)
    return (y * w).sum(dim=1, keepdim=True)


@dataclass(frozen=True)
class ModelAccelerationConfig:
    """Settings of the model acceleration (seed 003 Table 1 / sec. 5.1 defaults).

    :param horizon: n, model steps of the longest n-step target (0: plain TD(0) target).
    :param lam: lambda of the lambda-return.
    :param imagination: N, imagined updates per real update (0: none).
    :param gp_window: real transitions the GP is fitted on (the latest ones).
    :param gp_iterations: L-BFGS iterations of the first GP fit; :param gp_warm_iterations: of each refit.
    :param gp_dtype: ``"float64"`` or ``"float32"`` (fit and cache).
    :param imagined_update: what an imagined update steps: ``"full"`` (Algorithm 1 line 15: critics,
        actor, entropy coefficient, target critics) or ``"critic"`` (critics and target critics only,
        so the actor and the entropy coefficient get one update per real update, as in plain SAC).
    """

    horizon: int = 4
    lam: float = 0.8
    imagination: int = 3
    gp_window: int = 400
    gp_iterations: int = 50
    gp_warm_iterations: int = 10
    gp_dtype: str = "float64"
    imagined_update: str = "full"

    def __post_init__(self) -> None:
        for name in ("horizon", "imagination", "gp_iterations", "gp_warm_iterations"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"ModelAccelerationConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if int(self.gp_window) < 2:
            raise ValueError(f"ModelAccelerationConfig.gp_window must be >= 2, got {self.gp_window}")
        if not (0.0 <= self.lam <= 1.0):
            raise ValueError(f"ModelAccelerationConfig.lam must be in [0, 1], got {self.lam}")
        if self.imagined_update not in ("full", "critic"):
            raise ValueError(
                "ModelAccelerationConfig.imagined_update must be 'full' or 'critic', "
                f"got {self.imagined_update!r}"
            )
        if self.gp_dtype not in ("float64", "float32"):
            raise ValueError(
                f"ModelAccelerationConfig.gp_dtype must be 'float64' or 'float32', got {self.gp_dtype!r}"
            )

    @classmethod
    def from_mapping(cls, overrides: Mapping[str, Any] | None = None) -> ModelAccelerationConfig:
        """Defaults with ``overrides`` applied (unknown keys raise, naming them)."""
        return config_from_mapping(cls, overrides)


class ModelAcceleratedSAC(SAC):
    """SAC with GP lambda-return targets and imagined updates (see the module docstring).

    :param args / kwargs: :class:`lfd_torch.rl.sac.SAC`'s (SB3's) arguments.
    :param acceleration: :class:`ModelAccelerationConfig` (or a mapping of its fields).
    :param reward_fn: the task's reward / termination / state consistency on predicted states
        (default: :meth:`PegReward.from_env` of the env).
    :param observation_scale: the per-component factors (7,) the env's observations were multiplied by
        before SB3 saw them (:class:`lfd_torch.rl.sac.ScaledObservation`, ``SACConfig.observation_scale``);
        the replay buffer, actor and critics then hold the scaled state, while the GP is fitted and
        :class:`PegReward` evaluated in the env's units (states are divided by the scale on the way in
        and multiplied on the way out). None: the env's units throughout.

    :ivar gp: the :class:`~lfd_torch.gp.DynamicsGP`; :ivar dynamics: ``x (B, 12) -> Delta s (B, 7)``
        used by the rollouts (default ``gp.predict_mean``; a test puts the true dynamics here).
    """

    def __init__(
        self,
        *args: Any,
        acceleration: ModelAccelerationConfig | Mapping[str, Any] | None = None,
        reward_fn: PegReward | None = None,
        observation_scale: Sequence[float] | None = None,
        **kwargs: Any,
    ) -> None:
        if acceleration is None or isinstance(acceleration, Mapping):
            acceleration = ModelAccelerationConfig.from_mapping(acceleration)
        self.acceleration: ModelAccelerationConfig = acceleration
        self.imagined_history: dict[str, list[float]] = {k: [] for k in UPDATE_KEYS}
        self.n_real_updates = 0
        self.n_imagined_updates = 0
        self.round_log: list[dict[str, Any]] = []
        self._round: dict[str, Any] = {}
        super().__init__(*args, **kwargs)
        if self.learning_starts < 2:
            raise ValueError(
                f"ModelAcceleratedSAC needs learning_starts >= 2 (the GP is fitted before the first update), "
                f"got {self.learning_starts}"
            )
        if reward_fn is None:
            reward_fn = PegReward.from_env(self.env.envs[0])  # type: ignore[union-attr]
        self.reward_fn = reward_fn
        dt = torch.float64 if acceleration.gp_dtype == "float64" else torch.float32
        self.gp = DynamicsGP(
            dtype=dt, iterations=acceleration.gp_iterations, warm_iterations=acceleration.gp_warm_iterations
        )
        self.dynamics: Callable[[torch.Tensor], torch.Tensor] = self.gp.predict_mean
        low, high = self.action_space.low, self.action_space.high  # type: ignore[union-attr]
        self._a_low = torch.as_tensor(low, dtype=torch.float64, device=self.device)
        self._a_half = torch.as_tensor((high - low) / 2.0, dtype=torch.float64, device=self.device)
        self._obs_scale: torch.Tensor | None = None
        if observation_scale is not None:
            sc = torch.as_tensor(np.asarray(observation_scale, dtype=np.float64), device=self.device)
            if sc.shape != tuple(self.observation_space.shape or ()):  # type: ignore[union-attr]
                raise ValueError(
                    f"observation_scale has shape {tuple(sc.shape)} but the observation space is "
                    f"{self.observation_space}"
                )
            if not bool(torch.isfinite(sc).all() and (sc > 0).all()):
                raise ValueError(
                    f"observation_scale must be positive finite factors, got {observation_scale!r}"
                )
            self._obs_scale = sc

    # ------------------------------------------------------------------ units
    def env_action(self, scaled: torch.Tensor) -> torch.Tensor:
        """SB3's scaled action in ``[-1, 1]`` (B, 5) -> the env's desired wrench (B, 5) float64."""
        return self._a_low + (scaled.to(torch.float64) + 1.0) * self._a_half

    def env_observation(self, obs: torch.Tensor) -> torch.Tensor:
        """SB3's (possibly scaled) observations (B, 7) -> the env's units (B, 7) float64."""
        obs = obs.to(torch.float64)
        return obs if self._obs_scale is None else obs / self._obs_scale

    def sb3_observation(self, obs: torch.Tensor) -> torch.Tensor:
        """The env's units (B, 7) -> SB3's (possibly scaled) observations (B, 7) float64."""
        obs = obs.to(torch.float64)
        return obs if self._obs_scale is None else obs * self._obs_scale

    # ------------------------------------------------------------------ the GP
    def latest_transitions(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The latest ``n`` (or fewer) real transitions of the replay buffer, oldest first, in the
        env's units: observations (k, 7), actions (k, 5), next observations (k, 7)."""
        rb = self.replay_buffer
        assert rb is not None
        size = rb.buffer_size if rb.full else rb.pos
        k = min(int(n), size)
        idx = (rb.pos - k + np.arange(k)) % rb.buffer_size
        obs = np.asarray(rb.observations[idx, 0], dtype=np.float64)
        nxt = np.asarray(rb.next_observations[idx, 0], dtype=np.float64)
        act = self.policy.unscale_action(np.asarray(rb.actions[idx, 0], dtype=np.float64))
        if self._obs_scale is not None:
            sc = self._obs_scale.cpu().numpy()
            obs, nxt = obs / sc, nxt / sc
        return obs, np.asarray(act, dtype=np.float64), nxt

    def refit_model(self) -> dict[str, Any]:
        """Fit the GP on the latest ``gp_window`` real transitions (warm start); returns its fit info."""
        obs, act, nxt = self.latest_transitions(self.acceleration.gp_window)
        self.gp.fit(np.concatenate([obs, act], axis=1), nxt - obs)
        return dict(self.gp.fit_info, n_train=len(obs), lml=self.gp.log_marginal_likelihood())

    def model_step(
        self, s: torch.Tensor, a_scaled: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One predicted transition: ``s`` (B, 7) as SB3 sees it (scaled by ``observation_scale`` if
        set), ``a_scaled`` (B, 5) in ``[-1, 1]`` -> ``(s' (B, 7) float64 as SB3 sees it, r (B,) float64,
        done (B,) bool)``; the GP and the reward work in the env's units."""
        s = self.env_observation(s)
        x = torch.cat([s, self.env_action(a_scaled)], dim=-1)
        s_next = self.reward_fn.consistent(s, s + self.dynamics(x))
        r, done = self.reward_fn(s, x[:, s.shape[1] :], s_next)
        self._round["model_steps"] = self._round.get("model_steps", 0) + 1
        return self.sb3_observation(s_next), r, done

    # ------------------------------------------------------------------ hooks
    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """Refit the GP, then :meth:`lfd_torch.rl.sac.SAC.train` (real updates, each followed by the
        imagined ones); the round's counters and wall-time split go to :attr:`round_log` and the logger."""
        t0 = time.perf_counter()
        fit = self.refit_model()
        t1 = time.perf_counter()
        self._round = {"imagined_s": 0.0, "n_imagined": 0, "model_steps": 0}
        self._imagined_stats: dict[str, list[float]] = {k: [] for k in UPDATE_KEYS}
        super().train(gradient_steps, batch_size)
        t2 = time.perf_counter()
        rnd = self._round
        self.n_real_updates += gradient_steps
        self.n_imagined_updates += rnd["n_imagined"]
        for k in UPDATE_KEYS:
            self.imagined_history[k].extend(self._imagined_stats[k])
        row = {
            "round": len(self.round_log),
            "env_steps": int(self.num_timesteps),
            "n_real": int(gradient_steps),
            "n_imagined": int(rnd["n_imagined"]),
            "model_steps": int(rnd["model_steps"]),
            "gp_fit_s": t1 - t0,
            "real_update_s": (t2 - t1) - rnd["imagined_s"],
            "imagined_update_s": rnd["imagined_s"],
            "gp_n_train": int(fit["n_train"]),
            "gp_lml": float(fit["lml"]),
            "gp_evaluations": int(fit["evaluations"]),
            "gp_fit_failed": bool(fit["failed"]),
        }
        self.round_log.append(row)
        for key, k in (
            ("real_updates", "n_real"),
            ("imagined_updates", "n_imagined"),
            ("gp_fit_s", "gp_fit_s"),
            ("real_update_s", "real_update_s"),
            ("imagined_update_s", "imagined_update_s"),
            ("gp_lml", "gp_lml"),
        ):
            self.logger.record(f"train/{key}", row[k])
        self.logger.record("train/real_updates_total", self.n_real_updates)
        self.logger.record("train/imagined_updates_total", self.n_imagined_updates)
        if self._imagined_stats["critic_loss"]:
            self.logger.record(
                "train/imagined_critic_loss", float(np.mean(self._imagined_stats["critic_loss"]))
            )

    def critic_target_values(self, replay_data: ReplayBufferSamples, ent_coef: torch.Tensor) -> torch.Tensor:
        """The lambda-return (eq. 28-29) over ``horizon`` GP steps (plain SAC's target at ``horizon = 0``)."""
        n = self.acceleration.horizon
        if n == 0:
            return super().critic_target_values(replay_data, ent_coef)
        if replay_data.discounts is not None:
            raise ValueError(
                "ModelAcceleratedSAC: n-step replay buffers (per-sample discounts) are not supported"
            )
        states = [replay_data.next_observations.to(torch.float64)]
        a, logp = self.actor.action_log_prob(replay_data.next_observations)
        actions, log_probs = [a], [logp.reshape(-1)]
        rewards = [replay_data.rewards.reshape(-1).to(torch.float64)]
        dones = [replay_data.dones.reshape(-1).to(torch.float64)]
        for _ in range(n):
            s_next, r, d = self.model_step(states[-1], actions[-1])
            a, logp = self.actor.action_log_prob(s_next.to(replay_data.next_observations.dtype))
            states.append(s_next)
            actions.append(a)
            log_probs.append(logp.reshape(-1))
            rewards.append(r)
            dones.append(d.to(torch.float64))
        B = rewards[0].shape[0]
        s_all = torch.cat(states, dim=0).to(replay_data.next_observations.dtype)
        q = torch.cat(self.critic_target(s_all, torch.cat(actions, dim=0)), dim=1)
        q_min = torch.min(q, dim=1).values.reshape(n + 1, B).T  # (B, n+1)
        y = lambda_return(
            torch.stack(rewards, 1),
            torch.stack(dones, 1),
            torch.stack(log_probs, 1).to(torch.float64),
            q_min.to(torch.float64),
            self.gamma,
            ent_coef.to(torch.float64),
            self.acceleration.lam,
        )
        return y.to(replay_data.rewards.dtype)

    def after_gradient_step(
        self, replay_data: ReplayBufferSamples, step: int, stats: dict[str, list[float]] | None
    ) -> None:
        """``imagination`` SAC updates on virtual transitions from the batch's states (not stored)."""
        N = self.acceleration.imagination
        if N == 0:
            return
        t0 = time.perf_counter()
        s = replay_data.observations
        for _ in range(N):
            with torch.no_grad():
                a, _ = self.actor.action_log_prob(s)
                s_next, r, d = self.model_step(s, a)
            virtual = ReplayBufferSamples(
                observations=s,
                actions=a.to(replay_data.actions.dtype),
                next_observations=s_next.to(s.dtype),
                dones=d.to(replay_data.dones.dtype).reshape(-1, 1),
                rewards=r.to(replay_data.rewards.dtype).reshape(-1, 1),
            )
            if self.acceleration.imagined_update == "full":
                self.gradient_step(virtual, step, self._imagined_stats)
            else:
                self.critic_gradient_step(virtual, step, self._imagined_stats)
            self._round["n_imagined"] += 1
        self._round["imagined_s"] += time.perf_counter() - t0

    def critic_gradient_step(
        self, replay_data: ReplayBufferSamples, step: int, stats: dict[str, list[float]] | None = None
    ) -> None:
        """The critic half of :meth:`lfd_torch.rl.sac.SAC.gradient_step` (eq. 15 and the Polyak update
        of the target critics, SB3's code and order) with the current entropy coefficient; the actor and
        the entropy coefficient are not stepped (``imagined_update='critic'``)."""
        if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
            ent_coef = torch.exp(self.log_ent_coef.detach())
        else:
            ent_coef = self.ent_coef_tensor
        with torch.no_grad():
            target_q_values = self.critic_target_values(replay_data, ent_coef)
        current_q_values = self.critic(replay_data.observations, replay_data.actions)
        q_losses = [F.mse_loss(current_q, target_q_values) for current_q in current_q_values]
        critic_loss = 0.5 * sum(q_losses)
        assert isinstance(critic_loss, torch.Tensor)
        if stats is not None:
            stats["ent_coef"].append(ent_coef.item())
            stats["critic_loss"].append(critic_loss.item())
            stats["q1_loss"].append(q_losses[0].item())
            stats["q2_loss"].append(q_losses[1].item() if len(q_losses) > 1 else float("nan"))
        self.critic.optimizer.zero_grad()
        critic_loss.backward()
        self.critic.optimizer.step()
        if step % self.target_update_interval == 0:
            polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
            polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

    # ------------------------------------------------------------------ state
    def acceleration_state(self) -> dict[str, Any]:
        """Counters, the GP, the imagined losses and every update round's log (:attr:`round_log`, as
        JSON text) as tensors / plain values (for checkpoints)."""
        out: dict[str, Any] = {
            "n_real_updates": self.n_real_updates,
            "n_imagined_updates": self.n_imagined_updates,
            "imagined": {k: torch.tensor(v, dtype=torch.float64) for k, v in self.imagined_history.items()},
            "round_log": json.dumps(self.round_log),
        }
        if self.gp.is_fitted:
            out["gp"] = self.gp.state()
        return out

    def load_acceleration_state(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`acceleration_state` (the GP, so the next refit warm-starts as before; the
        round log, so a resumed run's ``sac_gp_rounds`` holds every round; a checkpoint written before
        the round log was saved restores none)."""
        self.n_real_updates = int(state["n_real_updates"])
        self.n_imagined_updates = int(state["n_imagined_updates"])
        self.imagined_history = {k: [float(x) for x in state["imagined"][k].tolist()] for k in UPDATE_KEYS}
        self.round_log = list(json.loads(state["round_log"])) if "round_log" in state else []
        if "gp" in state:
            self.gp = DynamicsGP.from_state(state["gp"])
            self.dynamics = self.gp.predict_mean


class SACGPAgent(SACAgent):
    """Model-accelerated SAC as an experiment method: :class:`~lfd_torch.rl.sac.SACAgent` (same
    training loop, records, logging, evaluation hook, checkpoints: :class:`lfd_torch.rl.agent.SB3Agent`)
    on a :class:`ModelAcceleratedSAC`.

    :param config: :class:`~lfd_torch.rl.sac.SACConfig` or a mapping (the same SAC hyper-parameters as
        plain SAC: seed 003 Table 1).
    :param acceleration: :class:`ModelAccelerationConfig` or a mapping (n, lambda, N, the GP's window
        and iterations).
    :param seed: run seed; :param name: method name in the records.

    Checkpoints: the parent's ``last.pt`` plus ``last_model.pt`` beside it (the GP with its
    hyper-parameters, so a resumed run's next refit warm-starts as the uninterrupted run's does; the
    update counters; the imagined updates' losses).
    """

    model: ModelAcceleratedSAC | None

    def __init__(
        self,
        config: SACConfig | Mapping[str, Any] | None = None,
        *,
        acceleration: ModelAccelerationConfig | Mapping[str, Any] | None = None,
        seed: int = 0,
        name: str = "sac_gp",
    ) -> None:
        super().__init__(config, seed=seed, name=name)
        if acceleration is None or isinstance(acceleration, Mapping):
            acceleration = ModelAccelerationConfig.from_mapping(acceleration)
        elif not isinstance(acceleration, ModelAccelerationConfig):
            raise TypeError(
                "acceleration must be a ModelAccelerationConfig or a mapping, "
                f"got {type(acceleration).__name__}"
            )
        self.acceleration: ModelAccelerationConfig = acceleration

    def _make_model(self, env: gym.Env) -> ModelAcceleratedSAC:
        """The :class:`ModelAcceleratedSAC` on the tracked env in SB3's ``Monitor`` (with
        :class:`~lfd_torch.rl.sac.ScaledObservation` when ``config.observation_scale`` is set: the
        networks and the buffer see the scaled state, the GP and the reward the env's units); the
        reward on predicted states takes N_max, H and the limits from ``env``."""
        env_sb3: gym.Env = Monitor(self.tracker)
        if self.config.observation_scale is not None:
            env_sb3 = ScaledObservation(env_sb3, self.config.observation_scale)
        return ModelAcceleratedSAC(
            "MlpPolicy",
            env_sb3,
            seed=self.seed,
            verbose=0,
            acceleration=self.acceleration,
            reward_fn=PegReward.from_env(env),
            observation_scale=self.config.observation_scale,
            **self.config.sb3_kwargs(),
        )

    @staticmethod
    def _model_path(path: Path) -> Path:
        return path.with_name(path.stem + "_model" + path.suffix)

    def save_checkpoint(self, path: str | Path | None = None) -> Path:
        """The parent's checkpoint and, beside it (``<name>_model.pt``), the model acceleration's
        state (tensors only)."""
        out = super().save_checkpoint(path)
        assert self.model is not None
        state = dict(self.model.acceleration_state(), config=json.dumps(asdict(self.acceleration)))
        save_checkpoint(self._model_path(out), state)
        return out

    def load_checkpoint(self, path: str | Path, env: gym.Env | None = None) -> None:
        """Restore :meth:`save_checkpoint` (both files; weights-only loads)."""
        model_path = self._model_path(Path(path))
        if not model_path.exists():
            raise FileNotFoundError(
                f"{model_path}: the model-acceleration part of checkpoint {path} is missing"
            )
        state = load_checkpoint(model_path)
        # a checkpoint written before a field existed ran with that field's default
        saved = {**asdict(ModelAccelerationConfig()), **json.loads(state["config"])}
        if saved != asdict(self.acceleration):
            raise ValueError(f"checkpoint {path} was written with another acceleration config: {saved}")
        super().load_checkpoint(path, env)
        assert self.model is not None
        self.model.load_acceleration_state(state)

    def run_extensions(self) -> dict[str, Any]:
        """The parent's (losses per round, per-episode timing, config) plus the acceleration config,
        the update counters, each round's GP / update figures (:attr:`ModelAcceleratedSAC.round_log`)
        and the run's wall-time split: env steps, GP refits, real updates, imagined updates [s]."""
        ext = super().run_extensions()
        m = self.model
        rounds = [] if m is None else list(m.round_log)
        ext.update(
            {
                "sac_gp_config": asdict(self.acceleration),
                "sac_gp_updates": {
                    "real": 0 if m is None else m.n_real_updates,
                    "imagined": 0 if m is None else m.n_imagined_updates,
                },
                "sac_gp_rounds": rounds,
                "sac_gp_time_split": {
                    "env_s": float(sum(t["env_s"] for t in self.timing)),
                    "gp_fit_s": float(sum(r["gp_fit_s"] for r in rounds)),
                    "real_update_s": float(sum(r["real_update_s"] for r in rounds)),
                    "imagined_update_s": float(sum(r["imagined_update_s"] for r in rounds)),
                    "policy_s": float(sum(t["policy_s"] for t in self.timing)),
                },
            }
        )
        return ext
