"""DDPG from demonstrations on the snap-fit: a documented variant of seed 002's DDPG, reported beside
the paper's settings (issue 16).

Why: with the paper's settings no exploration policy ever reaches a success on
``lfd_torch/SnapFit-v0`` (README, "Why the paper's DDPG does not learn here"): the sparse success
reward (eq. 5) never reaches the learner. In an LfD codebase the natural remedy is DDPG from
demonstrations (Vecerik et al. 2017, "Leveraging Demonstrations for Deep Reinforcement Learning on
Robotics Problems with Sparse Rewards"; Nair et al. 2018, "Overcoming Exploration in Reinforcement
Learning with Demonstrations"):

* **Demonstrations** (:func:`record_demonstrations`): before training, ``demo_episodes`` episodes of
  the scripted resolved-rate teacher (:func:`lfd_torch.sim.tasks.snap_fit.resolved_rate_action`,
  ``demo_down`` [m] per step) from the env's own contact-switch starts of the training distribution
  (reset seeds :func:`demo_seed` ``(run seed, j)``, disjoint from the training and evaluation seeds),
  its actions in the action box, stored as the learner sees them: the same state transform
  (eq. 1 -> :class:`~lfd_torch.rl.ddpg.StateTransform`), actions in SB3's [-1, 1] scale, the env's
  reward (eq. 4-6) and the same done rule (the end at ``step_max`` terminal). Every episode is kept,
  failed ones included (they are transitions of the same MDP). The teacher reads the true base pose
  (the simulator's): a privileged demonstrator, like the human's kinesthetic demonstration.
* **A separate demonstration buffer sampled in a fixed ratio** (Nair et al.'s design): the
  demonstrations go into their own replay buffer (:attr:`DDPGfD.demo_buffer`, sized to hold all of
  them, never written again), so the paper's FIFO replay of 20 000 agent transitions is unchanged and
  cannot overwrite them. Each mini-batch of ``batch_size`` (64, the paper's) draws
  ``round(demo_batch_fraction * batch_size)`` rows uniformly from the demonstrations and the rest
  from the agent's FIFO buffer.
* **Optional pre-training** (``demo_pretrain_steps``; DQfD's phase, Hester et al. 2018): that many
  updates on demonstration-only batches before the first env step.
* **Optional behaviour-cloning term with a Q-filter** (Nair et al. eq. 2-3): the actor minimises
  ``-mean_B Q(s, mu(s)) + bc_weight * mean_{demo rows} [ ||mu(s) - a_demo||^2 * 1(Q(s, a_demo) >
  Q(s, mu(s))) ]`` (actions in SB3's [-1, 1] scale; with ``q_filter`` off the indicator is 1).
  ``bc_weight`` 0: DDPGfD as Vecerik et al. (without their prioritised replay and n-step returns).

Everything else is the paper's DDPG (:class:`lfd_torch.rl.ddpg.DDPGConfig`'s defaults): networks,
learning rates, gamma, tau, FIFO size, batch size, OU -> parameter-noise switch. With
``demo_episodes`` = 0 the agent is plain DDPG record for record and weight for weight (test).
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import polyak_update

from lfd_torch.rl.ddpg import DDPG, DDPGAgent, DDPGConfig, StateTransform

__all__ = ["DDPGDemoAgent", "DDPGDemoConfig", "DDPGfD", "demo_seed", "record_demonstrations"]

#: demonstration episode ``j`` of run seed ``s`` is reset with ``episode_seed(s, DEMO_EPISODE_OFFSET + j)``
DEMO_EPISODE_OFFSET = 900_000


def demo_seed(seed: int, j: int) -> int:
    """Reset seed of demonstration episode ``j`` of run ``seed``: ``s * 1_000_003 + 900_000 + j``
    (training episodes use ``s * 1_000_003 + k``, ``k`` < 900 000; the snap-fit evaluation
    conditions ``160_000 + 10_000 s + ...``, below it for s < 74)."""
    from lfd_torch.rl.episodes import episode_seed

    return episode_seed(seed, DEMO_EPISODE_OFFSET + int(j))


def _concat(a: ReplayBufferSamples, b: ReplayBufferSamples) -> ReplayBufferSamples:
    """Row-wise concatenation of two replay samples (``a`` first)."""
    return ReplayBufferSamples(
        observations=torch.cat([a.observations, b.observations]),
        actions=torch.cat([a.actions, b.actions]),
        next_observations=torch.cat([a.next_observations, b.next_observations]),
        dones=torch.cat([a.dones, b.dones]),
        rewards=torch.cat([a.rewards, b.rewards]),
    )


class DDPGfD(DDPG):
    """:class:`lfd_torch.rl.ddpg.DDPG` with a demonstration buffer sampled in a fixed ratio and an
    optional Q-filtered behaviour-cloning term (module docstring).

    :param demo_batch_fraction: share of each mini-batch drawn from :attr:`demo_buffer` (0, 1).
    :param bc_weight: weight of the behaviour-cloning term (0: none). :param q_filter: apply it only
        where the critic rates the demonstrated action above the actor's.
    Other arguments: :class:`~lfd_torch.rl.ddpg.DDPG`'s. :attr:`demo_buffer` is set by the agent
    (None or empty: every update is the parent's, unchanged).
    """

    def __init__(
        self, *args: Any, demo_batch_fraction: float = 0.25, bc_weight: float = 0.0, q_filter: bool = True,
        **kwargs: Any,
    ) -> None:  # fmt: skip
        self.demo_batch_fraction = float(demo_batch_fraction)
        self.bc_weight = float(bc_weight)
        self.q_filter = bool(q_filter)
        self.demo_buffer: ReplayBuffer | None = None
        #: per update with demonstrations: the share of demo rows that passed the Q-filter
        self.q_filter_pass: list[float] = []
        super().__init__(*args, **kwargs)

    @property
    def n_demo_rows(self) -> int:
        """Demonstration rows per mini-batch (0 without demonstrations)."""
        db = self.demo_buffer
        if db is None or db.size() == 0:
            return 0
        return int(round(self.demo_batch_fraction * self.batch_size))

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """SB3 2.9.2's ``TD3.train`` with each batch = ``batch_size - k`` agent rows then ``k``
        demonstration rows, and the actor loss plus the Q-filtered BC term on the demo rows. Without
        demonstrations (``k`` = 0) it is the parent's ``train``."""
        k = self.n_demo_rows
        if k == 0:
            return super().train(gradient_steps, batch_size)
        assert self.demo_buffer is not None and self.replay_buffer is not None
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        losses: dict[str, list[float]] = {"actor": [], "critic": [], "bc": []}
        for _ in range(gradient_steps):
            agent_rows = self.replay_buffer.sample(batch_size - k, env=self._vec_normalize_env)
            demo_rows = self.demo_buffer.sample(k, env=self._vec_normalize_env)
            self._gradient_step(_concat(agent_rows, demo_rows), k, losses)
        self._log_losses(losses)

    def pretrain(self, steps: int) -> None:
        """``steps`` updates on batches of demonstrations only (``batch_size`` rows each), before
        the first env step (the learning rates, losses and target updates of :meth:`train`)."""
        assert self.demo_buffer is not None and self.demo_buffer.size() > 0
        self.policy.set_training_mode(True)  # (the learning rates are constant, set at construction)
        losses: dict[str, list[float]] = {"actor": [], "critic": [], "bc": []}
        for _ in range(int(steps)):
            d = self.demo_buffer.sample(self.batch_size, env=self._vec_normalize_env)
            self._gradient_step(d, self.batch_size, losses)
        self.policy.set_training_mode(False)

    def _gradient_step(self, d: ReplayBufferSamples, k: int, losses: dict[str, list[float]]) -> None:
        """One update of TD3.train on batch ``d`` whose last ``k`` rows are demonstrations."""
        self._n_updates += 1
        with torch.no_grad():
            noise = d.actions.clone().data.normal_(0, self.target_policy_noise)
            noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
            next_actions = (self.actor_target(d.next_observations) + noise).clamp(-1, 1)
            next_q = torch.cat(self.critic_target(d.next_observations, next_actions), dim=1)
            next_q, _ = torch.min(next_q, dim=1, keepdim=True)
            target_q = d.rewards + (1 - d.dones) * self.gamma * next_q
        current_q = self.critic(d.observations, d.actions)
        critic_loss = sum(F.mse_loss(q, target_q) for q in current_q)
        assert isinstance(critic_loss, torch.Tensor)
        losses["critic"].append(critic_loss.item())
        self.critic.optimizer.zero_grad()
        critic_loss.backward()
        self.critic.optimizer.step()
        if self._n_updates % self.policy_delay != 0:
            return
        mu = self.actor(d.observations)
        q_mu = self.critic.q1_forward(d.observations, mu)
        actor_loss = -q_mu.mean()
        if self.bc_weight > 0:
            mu_d, a_d = mu[-k:], d.actions[-k:]
            if self.q_filter:
                with torch.no_grad():
                    keep = (self.critic.q1_forward(d.observations[-k:], a_d) > q_mu[-k:]).float()
                self.q_filter_pass.append(float(keep.mean()))
            else:
                keep = torch.ones(k, 1, dtype=mu.dtype, device=mu.device)
            bc = (((mu_d - a_d) ** 2).sum(dim=1, keepdim=True) * keep).mean()
            losses["bc"].append(bc.item())
            actor_loss = actor_loss + self.bc_weight * bc
        losses["actor"].append(actor_loss.item())
        self.actor.optimizer.zero_grad()
        actor_loss.backward()
        self.actor.optimizer.step()
        polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
        polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
        polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
        polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)

    def _log_losses(self, losses: dict[str, list[float]]) -> None:
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if losses["actor"]:
            self.logger.record("train/actor_loss", np.mean(losses["actor"]))
        if losses["bc"]:
            self.logger.record("train/bc_loss", np.mean(losses["bc"]))
        self.logger.record("train/critic_loss", np.mean(losses["critic"]))


def record_demonstrations(
    env: gym.Env,
    buffer: ReplayBuffer,
    transform: StateTransform,
    scale_action: Any,
    n_episodes: int,
    seed: int,
    *,
    down: float = 0.002,
) -> dict[str, Any]:
    """Run ``n_episodes`` of the scripted resolved-rate teacher on ``env`` (a snap-fit env in the
    joint-offset mode with the 26-d state) from :func:`demo_seed` starts and add every transition to
    ``buffer`` as the learner's own would be stored (module docstring).

    :param transform: the agent's state transform (26,) -> (obs_dim,).
    :param scale_action: env action (7,) -> SB3's [-1, 1] scale (the policy's ``scale_action``).
    The end at ``step_max`` is stored as gymnasium's ``truncated``; the buffer's
    ``handle_timeout_termination`` decides, as for the agent's own transitions, whether the critic's
    target treats it as terminal.
    :returns: ``episodes``, ``successes``, ``transitions`` (= env steps), ``outcomes``, ``wall_s``,
        ``mean_return``, ``seeds`` [first, last].
    """
    from lfd_torch.sim.tasks.snap_fit import resolved_rate_action

    raw = env.unwrapped
    low, high = env.action_space.low, env.action_space.high
    t0 = time.perf_counter()
    outcomes: Counter[str] = Counter()
    returns, n_steps, successes = [], 0, 0
    for j in range(n_episodes):
        obs, _ = env.reset(seed=demo_seed(seed, j))
        x = transform(obs, raw.fixture_pos[:2])
        done, ret = False, 0.0
        while not done:
            a = np.clip(resolved_rate_action(raw, down), low, high)
            obs2, r, term, trunc, info = env.step(a)
            x2 = transform(obs2, raw.fixture_pos[:2])
            done = bool(term or trunc)
            buffer.add(
                x[None], x2[None], np.asarray(scale_action(a), np.float32)[None], np.array([r]),
                np.array([done]), [{"TimeLimit.truncated": bool(trunc and not term)}],
            )  # fmt: skip
            x, ret, n_steps = x2, ret + float(r), n_steps + 1
        ok = bool(info.get("success", False))
        successes += ok
        outcomes["success" if ok else str(info.get("failure_reason"))] += 1
        returns.append(ret)
    return {
        "episodes": int(n_episodes),
        "successes": int(successes),
        "transitions": int(n_steps),
        "outcomes": dict(outcomes),
        "mean_return": float(np.mean(returns)) if returns else float("nan"),
        "wall_s": time.perf_counter() - t0,
        "seeds": [demo_seed(seed, 0), demo_seed(seed, n_episodes - 1)] if n_episodes else [],
        "down_m": float(down),
    }


@dataclass(frozen=True)
class DDPGDemoConfig(DDPGConfig):
    """:class:`~lfd_torch.rl.ddpg.DDPGConfig` (the paper's settings) plus the demonstrations.

    :param demo_episodes: N, teacher episodes recorded before training (0: plain DDPG).
    :param demo_down: the teacher's downward step [m] (:func:`resolved_rate_action`'s ``down``).
    :param demo_batch_fraction: share of each mini-batch drawn from the demonstrations, in (0, 1).
    :param bc_weight: weight of the behaviour-cloning term (0: none); :param q_filter: Nair et al.'s
        Q-filter on it.
    :param demo_pretrain_steps: updates on demonstration-only batches after recording, before the
        first env step (0: none; DQfD's pre-training phase, Hester et al. 2018).
    """

    demo_episodes: int = 0
    demo_down: float = 0.002
    demo_batch_fraction: float = 0.25
    bc_weight: float = 0.0
    q_filter: bool = True
    demo_pretrain_steps: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if int(self.demo_episodes) != self.demo_episodes or self.demo_episodes < 0:
            raise ValueError(
                f"DDPGDemoConfig.demo_episodes must be an integer >= 0, got {self.demo_episodes!r}"
            )
        if not 0.0 < self.demo_batch_fraction < 1.0:
            raise ValueError(
                f"DDPGDemoConfig.demo_batch_fraction must be in (0, 1), got {self.demo_batch_fraction!r}"
            )
        k = round(self.demo_batch_fraction * self.batch_size)
        if self.demo_episodes > 0 and not 1 <= k < self.batch_size:
            raise ValueError(
                f"DDPGDemoConfig: demo_batch_fraction {self.demo_batch_fraction} of batch_size "
                f"{self.batch_size} gives {k} demonstration rows; need 1 .. batch_size - 1"
            )
        if not (np.isfinite(self.bc_weight) and self.bc_weight >= 0):
            raise ValueError(f"DDPGDemoConfig.bc_weight must be a finite number >= 0, got {self.bc_weight!r}")
        if int(self.demo_pretrain_steps) != self.demo_pretrain_steps or self.demo_pretrain_steps < 0:
            raise ValueError(
                "DDPGDemoConfig.demo_pretrain_steps must be an integer >= 0, "
                f"got {self.demo_pretrain_steps!r}"
            )
        if self.demo_pretrain_steps > 0 and self.demo_episodes == 0:
            raise ValueError("DDPGDemoConfig.demo_pretrain_steps > 0 needs demo_episodes > 0")
        if not (np.isfinite(self.demo_down) and self.demo_down > 0):
            raise ValueError(f"DDPGDemoConfig.demo_down must be a length > 0 m, got {self.demo_down!r}")

    def sb3_kwargs(self, action_dim: int) -> dict[str, Any]:
        """:class:`DDPGfD`'s keyword arguments: the parent's plus the demonstration settings."""
        kw = super().sb3_kwargs(action_dim)
        kw.update(
            demo_batch_fraction=self.demo_batch_fraction, bc_weight=self.bc_weight, q_filter=self.q_filter
        )
        return kw


_DEMO_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


class DDPGDemoAgent(DDPGAgent):
    """Seed 002's DDPG pose adjustment trained from demonstrations (module docstring): a
    :class:`~lfd_torch.rl.ddpg.DDPGAgent` whose model is a :class:`DDPGfD` and whose demonstration
    buffer is filled before the first training episode (not again on resume: the checkpoint keeps it).

    :param config: :class:`DDPGDemoConfig` or a mapping of its fields. :param seed: run seed.
    :param name: the method name in the records.
    """

    config_class = DDPGDemoConfig
    model_class = DDPGfD
    config: DDPGDemoConfig
    model: DDPGfD | None

    def __init__(
        self,
        config: DDPGDemoConfig | Mapping[str, Any] | None = None,
        *,
        seed: int = 0,
        name: str = "ddpg_demo",
    ) -> None:
        super().__init__(config, seed=seed, name=name)
        #: what recording the demonstrations cost (:func:`record_demonstrations`' summary)
        self.demo_stats: dict[str, Any] = {}

    def _make_model(self, env: gym.Env) -> DDPG:
        """:class:`DDPGfD` (the parent's wrappers), with an empty demonstration buffer sized for
        ``demo_episodes * step_max`` transitions when ``demo_episodes`` > 0."""
        self._raw_env = env
        model = super()._make_model(env)
        assert isinstance(model, DDPGfD)
        n = self.config.demo_episodes
        if n > 0:
            step_max = int(env.unwrapped.step_max)
            model.demo_buffer = ReplayBuffer(
                n * step_max, model.observation_space, model.action_space, device=model.device,
                n_envs=1, handle_timeout_termination=not self.config.timeout_is_terminal,
            )  # fmt: skip
        return model

    def _before_training(self, resumed: bool) -> None:
        """Record the demonstrations (a fresh run with ``demo_episodes`` > 0)."""
        m = self.model
        if resumed or m is None or m.demo_buffer is None:
            return
        cfg = self.config
        self.demo_stats = record_demonstrations(
            self._raw_env, m.demo_buffer, self.transform, m.policy.scale_action, cfg.demo_episodes,
            self.seed, down=cfg.demo_down,
        )  # fmt: skip
        if cfg.demo_pretrain_steps > 0:
            t0 = time.perf_counter()
            m.pretrain(cfg.demo_pretrain_steps)
            self.demo_stats["pretrain_steps"] = int(cfg.demo_pretrain_steps)
            self.demo_stats["pretrain_wall_s"] = time.perf_counter() - t0

    def _extensions(self) -> dict[str, Any]:
        """The parent's, plus ``ddpg_demo_stats`` (the demonstrations' episodes, successes, env steps,
        wall seconds) and the mean Q-filter pass rate."""
        out = super()._extensions()
        m = self.model
        out["ddpg_demo_stats"] = dict(self.demo_stats)
        out["ddpg_demo_q_filter_pass_mean"] = (
            float(np.mean(m.q_filter_pass)) if m is not None and m.q_filter_pass else None
        )
        return out

    def _checkpoint_extra(self) -> dict[str, Any]:
        """The parent's plus the demonstration buffer's arrays and the recording summary."""
        extra = super()._checkpoint_extra()
        m = self.model
        assert m is not None
        db = m.demo_buffer
        demo: dict[str, Any] = {"stats": json.dumps(self.demo_stats)}
        if db is not None:
            demo.update(pos=int(db.pos), full=bool(db.full))
            for k in _DEMO_ARRAYS:
                demo[k] = torch.from_numpy(np.ascontiguousarray(getattr(db, k)).copy())
        extra["demonstrations"] = demo
        return extra

    def _restore_extra(self, agent_state: Mapping[str, Any]) -> None:
        super()._restore_extra(agent_state)
        m = self.model
        assert m is not None
        demo = agent_state["demonstrations"]
        self.demo_stats = json.loads(demo["stats"])
        db = m.demo_buffer
        if db is None:
            return
        for k in _DEMO_ARRAYS:
            a, src = getattr(db, k), demo[k].numpy()
            if a.shape != src.shape:
                raise ValueError(f"demonstration buffer {k}: checkpoint shape {src.shape} != model {a.shape}")
            a[...] = src
        db.pos, db.full = int(demo["pos"]), bool(demo["full"])
