"""DDPG pose adjustment on the snap-fit (seed 002 sec. III-B, Algorithm 1), built on stable-baselines3.

* :class:`DDPG` subclasses ``stable_baselines3.DDPG`` (SB3's TD3 with one critic, no target policy
  smoothing and no policy delay). What it adds, each switched off by default so that the subclass
  reproduces plain SB3 DDPG weight for weight (a test):

  - separate actor / critic learning rates (seed 002: critic 1e-4, the actor tenfold smaller):
    :meth:`DDPG._update_learning_rate` sets each optimiser's own rate (SB3 has one schedule for all);
  - **adaptive parameter-space noise** (Plappert et al. 2018, "Parameter Space Noise for
    Exploration"; seed 002 eq. 12): :class:`ParameterNoise`. At each episode start a copy of the
    acting actor is perturbed, ``theta~ = theta + N(0, sigma^2 I)`` on every parameter except the
    layer-norm gains / biases; the episode's actions come from the copy. Before each new draw, the
    distance ``d = sqrt(mean_{s in B, i} (mu(s)_i - mu~(s)_i)^2)`` between the unperturbed and the
    perturbed actor is measured on a replay batch ``B`` (actions in SB3's [-1, 1] scale) and sigma is
    scaled by ``1 / 1.01`` when ``d > delta`` and by ``1.01`` otherwise (``delta``: the target
    distance). Algorithm 1 prints the noise on the target actor's line (``theta^mu' = theta^mu +
    N(0, sigma^2 I)``); we perturb the acting actor, as eq. 12 and Plappert et al. do. The target
    actor and the one that is evaluated (``predict``) stay unperturbed;
  - the **switch** from Ornstein-Uhlenbeck action noise (eq. 11, the early stage) to parameter noise
    "once the policy is stable" (:class:`ExplorationSwitch`): at the first episode end where the
    success rate over the last ``window`` training episodes is >= ``success_rate``, or after
    ``max_episodes`` episodes, whichever comes first (``None``: that rule is off). The episode index
    is kept (:attr:`DDPG.switch_episode`) and every training record says which noise it used.
  - a stop at an episode boundary (:attr:`DDPG.stop_requested`,
    :class:`lfd_torch.rl.agent.StopAtEpisodeBoundary`, as :class:`lfd_torch.rl.sac.SAC`).

* :class:`StateTransform` -- the observation the networks see: seed 002 eq. 1's 26-d state, or a
  subset of it (Table 2's ablation: ``"ft"`` force / torque only, ``"ft_pos"`` + position, ``"all"``
  the 26-d state), with the EE position rounded onto a grid of pitch ``c`` around the base (Fig. 9:
  lateral errors within ``c / 2`` of a node read as that node -- robustness to position errors,
  [33]), the Euler angles about the tool-down orientation ``(pi, 0, 0)`` wrapped to [-pi, pi) (the
  raw alpha sits at +-pi and flipped sign under sub-degree tilts: a 2 pi jump in the input between
  two states 2 mrad apart; issue 16's diagnosis) and fixed per-feature scales (rad, 10 Nm, 10 mm,
  rad, 10 N, 1 Nm) so no input dominates.
* :class:`DDPGConfig` -- seed 002 sec. IV-C as defaults (run settings and shared checks:
  :class:`lfd_torch.rl.agent.AgentConfig`); :class:`DDPGAgent` -- the experiment method, an
  :class:`lfd_torch.rl.agent.SB3Agent` (the life cycle it shares with
  :class:`lfd_torch.rl.sac.SACAgent`: SB3's loop, one training record per episode, tensor-only
  checkpoints with resume, periodic evaluation through the runner).

Settings (seed 002 sec. IV-C; SB3's DDPG default in brackets): actor / critic MLPs (300, 200) ReLU
[(400, 300)], Adam, critic lr 1e-4 and actor lr 1e-5 [1e-3 both], gamma 0.9 [0.99], tau 0.001
[0.005], FIFO replay 20 000 [1e6], **one** mini-batch size for both networks, 64 [256] (the paper
writes 32 for the critic and 64 for the actor; SB3 draws one batch per update), one update per env
step (Algorithm 1's inner loop) after ``learning_starts`` = 64 steps of uniform random actions
[100], ``step_max`` = 20 (the env's). OU noise: theta 0.15, sigma 0.3, dt 0.05 in SB3's [-1, 1]
action scale (stationary std ~0.12 of the joint-offset bound; the paper gives no values);
parameter noise: initial sigma 0.01, target distance 0.1, factor 1.01 (Plappert et al.'s scheme;
their DDPG used 0.2 as the target with larger actions). The episode's end at ``step_max`` is terminal
in the critic's target (``timeout_is_terminal``; SB3 would bootstrap through it). The actor has
layer normalisation after each hidden layer when parameter noise is on (Plappert et al.; the
paper's figure shows none): config ``actor_layer_norm``.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
from stable_baselines3 import DDPG as _SB3DDPG
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.type_aliases import RolloutReturn
from stable_baselines3.td3.policies import Actor, TD3Policy

from lfd_torch.eval.method import EnvRequirements, EpisodeContext
from lfd_torch.eval.results import EpisodeRecord
from lfd_torch.rl.agent import AgentConfig, SB3Agent, StopAtEpisodeBoundary

__all__ = [
    "DDPG",
    "DDPGAgent",
    "DDPGConfig",
    "ExplorationSwitch",
    "LayerNormTD3Policy",
    "ParameterNoise",
    "StateTransform",
    "STATE_FEATURES",
]

#: index sets of seed 002 eq. 1's 26-d state (q 0-6, tau 7-13, p 14-16, euler 17-19, wrench 20-25)
STATE_FEATURES: Mapping[str, tuple[int, ...]] = {
    "all": tuple(range(26)),
    "ft": tuple(range(20, 26)),
    "ft_pos": (14, 15, 16, 17, 18, 19, *range(20, 26)),
}
_SCALE_26 = np.array([1.0] * 7 + [10.0] * 7 + [0.01] * 3 + [1.0] * 3 + [10.0] * 3 + [1.0] * 3)
#: the Euler angles (alpha, beta, gamma) are read about this reference [rad], wrapped to [-pi, pi):
#: the tool pointing down (alpha = pi), where the raw alpha flips between +pi and -pi
_EULER_REF = np.array([np.pi, 0.0, 0.0])


# ---------------------------------------------------------------------------------------------------
# State
# ---------------------------------------------------------------------------------------------------


class StateTransform:
    """The networks' input from the 26-d state (module docstring).

    :param features: ``"all"`` / ``"ft"`` / ``"ft_pos"`` (:data:`STATE_FEATURES`).
    :param grid: pitch ``c`` [m] of the position grid (0: no rounding).
    """

    def __init__(self, features: str = "all", grid: float = 0.001) -> None:
        if features not in STATE_FEATURES:
            raise ValueError(f"state features must be one of {list(STATE_FEATURES)}, got {features!r}")
        if not (math.isfinite(grid) and grid >= 0):
            raise ValueError(f"grid pitch must be a finite length >= 0 m, got {grid!r}")
        self.features = features
        self.grid = float(grid)
        self.index = np.asarray(STATE_FEATURES[features])

    @property
    def size(self) -> int:
        """Input dimension."""
        return int(self.index.size)

    def __call__(self, state: np.ndarray, base_xy: np.ndarray) -> np.ndarray:
        """``state`` (26,) or (N, 26), ``base_xy`` (2,) the base centre [m] -> (size,) / (N, size)."""
        s = np.array(state, dtype=np.float64)
        if s.shape[-1] != 26:
            raise ValueError(f"need the 26-d multimodal state, got shape {s.shape}")
        rel = s[..., 14:16] - np.asarray(base_xy, float)  # EE x, y relative to the base centre
        s[..., 14:16] = self.grid * np.round(rel / self.grid) if self.grid > 0 else rel
        s[..., 17:20] = (s[..., 17:20] - _EULER_REF + np.pi) % (2 * np.pi) - np.pi
        s = s / _SCALE_26
        return s[..., self.index]


class _StateWrapper(gym.ObservationWrapper):
    """Applies a :class:`StateTransform` to the env's 26-d observation (training episodes)."""

    def __init__(self, env: gym.Env, transform: StateTransform) -> None:
        super().__init__(env)
        self.transform = transform
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(transform.size,), dtype=np.float64)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return self.transform(observation, self.env.unwrapped.fixture_pos[:2])


# ---------------------------------------------------------------------------------------------------
# Networks and noise
# ---------------------------------------------------------------------------------------------------


class LayerNormTD3Policy(TD3Policy):
    """SB3's TD3 / DDPG policy with layer normalisation after each hidden layer of the actor
    (``Linear -> LayerNorm -> activation``; Plappert et al. 2018's actor for parameter noise)."""

    def make_actor(self, features_extractor: Any = None) -> Actor:
        actor = super().make_actor(features_extractor)
        layers: list[nn.Module] = []
        for m in actor.mu:
            layers.append(m)
            if isinstance(m, nn.Linear) and m.out_features != actor.action_space.shape[0]:
                layers.append(nn.LayerNorm(m.out_features))
        actor.mu = nn.Sequential(*layers).to(self.device)
        return actor


def _perturbable(module: nn.Module) -> list[torch.Tensor]:
    """The parameters parameter noise perturbs: all but those of layer-norm modules."""
    skip = {id(p) for m in module.modules() if isinstance(m, nn.LayerNorm) for p in m.parameters()}
    return [p for p in module.parameters() if id(p) not in skip]


class ParameterNoise:
    """Adaptive parameter-space noise (Plappert et al. 2018; module docstring).

    :param initial_sigma: initial std of the parameter perturbation.
    :param target_distance: ``delta``, the action-space distance to keep [SB3's [-1, 1] scale].
    :param factor: sigma is multiplied / divided by this per adaptation (1.01).
    """

    def __init__(
        self, initial_sigma: float = 0.05, target_distance: float = 0.1, factor: float = 1.01
    ) -> None:
        if not (initial_sigma > 0 and target_distance > 0 and factor > 1):
            raise ValueError("ParameterNoise needs initial_sigma > 0, target_distance > 0, factor > 1")
        self.sigma = float(initial_sigma)
        self.target_distance = float(target_distance)
        self.factor = float(factor)
        self.last_distance: float = float("nan")

    def perturbed_copy(self, actor: nn.Module, generator: torch.Generator | None = None) -> nn.Module:
        """A deep copy of ``actor`` with ``N(0, sigma^2)`` added to each non-layer-norm parameter."""
        pert = copy.deepcopy(actor)
        pert.requires_grad_(False)
        with torch.no_grad():
            for p in _perturbable(pert):
                p.add_(torch.randn(p.shape, generator=generator, dtype=p.dtype, device=p.device) * self.sigma)
        return pert

    @staticmethod
    def distance(actor: nn.Module, perturbed: nn.Module, observations: torch.Tensor) -> float:
        """``sqrt(mean((mu(s) - mu~(s))^2))`` over a batch of observations (B, obs_dim)."""
        with torch.no_grad():
            return float(torch.sqrt(torch.mean((actor(observations) - perturbed(observations)) ** 2)))

    def adapt(self, distance: float) -> float:
        """Scale sigma towards the target distance; returns the new sigma."""
        self.last_distance = float(distance)
        if distance > self.target_distance:
            self.sigma /= self.factor
        else:
            self.sigma *= self.factor
        return self.sigma


@dataclass(frozen=True)
class ExplorationSwitch:
    """When OU action noise gives way to parameter noise (module docstring).

    :param window: training episodes in the success-rate window. :param success_rate: threshold.
    :param max_episodes: switch at the end of this episode at the latest (None: only the success rule).
    :param enabled: False: OU noise throughout (plain SB3 exploration).
    """

    window: int = 10
    success_rate: float = 0.5
    max_episodes: int | None = 300
    enabled: bool = True

    def fires(self, successes: Sequence[bool]) -> bool:
        """Whether to switch after the episodes with these outcomes (oldest first)."""
        if not self.enabled:
            return False
        n = len(successes)
        if self.max_episodes is not None and n >= self.max_episodes:
            return True
        return n >= self.window and float(np.mean(successes[-self.window :])) >= self.success_rate


# ---------------------------------------------------------------------------------------------------
# The algorithm
# ---------------------------------------------------------------------------------------------------


class DDPG(StopAtEpisodeBoundary, _SB3DDPG):
    """SB3's DDPG with separate learning rates, the OU -> parameter-noise switch and adaptive
    parameter noise (module docstring). Extra keyword arguments (all off by default):

    :param actor_learning_rate: the actor's rate (None: SB3's single ``learning_rate``).
    :param parameter_noise: a :class:`ParameterNoise` (None: never).
    :param switch: an :class:`ExplorationSwitch` (None: parameter noise from the first episode when
        ``parameter_noise`` is given, else never).
    :param noise_batch_size: replay observations on which the actor distance is measured.
    """

    def __init__(
        self,
        *args: Any,
        actor_learning_rate: float | None = None,
        parameter_noise: ParameterNoise | None = None,
        switch: ExplorationSwitch | None = None,
        noise_batch_size: int = 64,
        **kwargs: Any,
    ) -> None:
        self.actor_learning_rate = actor_learning_rate
        self.parameter_noise = parameter_noise
        self.switch = switch
        self.noise_batch_size = int(noise_batch_size)
        #: "ou" or "param": the exploration of the current episode
        self.exploration = "param" if (parameter_noise is not None and switch is None) else "ou"
        self.switch_episode: int | None = 0 if self.exploration == "param" else None
        self.episode_successes: list[bool] = []
        #: per episode: (exploration, sigma, measured distance) at its start
        self.noise_history: list[tuple[str, float, float]] = []
        self.perturbed_actor: nn.Module | None = None
        self._episode_start = True
        self._noise_gen: torch.Generator | None = None
        super().__init__(*args, **kwargs)

    # ------------------------------------------------------------------ learning rates
    def _update_learning_rate(self, optimizers: list[torch.optim.Optimizer] | torch.optim.Optimizer) -> None:
        super()._update_learning_rate(optimizers)
        if self.actor_learning_rate is not None:
            for g in self.actor.optimizer.param_groups:
                g["lr"] = self.actor_learning_rate

    def _setup_model(self) -> None:
        super()._setup_model()
        if self.actor_learning_rate is not None:
            for g in self.actor.optimizer.param_groups:
                g["lr"] = self.actor_learning_rate
        self._noise_gen = torch.Generator(device="cpu")
        self._noise_gen.manual_seed(0 if self.seed is None else int(self.seed) + 7919)

    # ------------------------------------------------------------------ exploration
    def _begin_episode(self) -> None:
        """At an episode start: adapt sigma on a replay batch, draw the perturbed actor."""
        pn = self.parameter_noise
        sigma = float("nan") if pn is None else pn.sigma
        dist = float("nan")
        if self.exploration == "param" and pn is not None:
            rb = self.replay_buffer
            if self.perturbed_actor is not None and rb is not None and rb.size() > 0:
                obs = rb.sample(self.noise_batch_size, env=self._vec_normalize_env).observations
                dist = pn.distance(self.actor, self.perturbed_actor, obs)
                pn.adapt(dist)
            self.perturbed_actor = pn.perturbed_copy(self.actor, self._noise_gen)
            sigma = pn.sigma
        self.noise_history.append((self.exploration, sigma, dist))

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """SB3's, except in a parameter-noise episode: the perturbed actor's action, no action noise."""
        if self._episode_start:
            self._episode_start = False
            self._begin_episode()
        if (
            self.exploration != "param"
            or self.num_timesteps < learning_starts
            or self.perturbed_actor is None
        ):
            return super()._sample_action(learning_starts, action_noise, n_envs)
        obs, _ = self.policy.obs_to_tensor(self._last_obs)
        with torch.no_grad():
            scaled = self.perturbed_actor(obs).cpu().numpy().reshape((-1, *self.action_space.shape))
        scaled = np.clip(scaled, -1, 1)
        return self.policy.unscale_action(scaled), scaled

    def _store_transition(
        self,
        replay_buffer: Any,
        buffer_action: np.ndarray,
        new_obs: Any,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """SB3's; at an episode end also the outcome for the switch rule."""
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        if dones[0]:
            self.episode_successes.append(bool(infos[0].get("success", infos[0].get("is_success", False))))
            self._episode_start = True
            if self.exploration == "ou" and self.parameter_noise is not None and self.switch is not None:
                if self.switch.fires(self.episode_successes):
                    self.exploration = "param"
                    self.switch_episode = len(self.episode_successes)

    def collect_rollouts(self, env, callback, train_freq, replay_buffer, action_noise=None, learning_starts=0,
                         log_interval=None) -> RolloutReturn:  # fmt: skip
        """SB3's, unless :attr:`stop_requested` (:class:`~lfd_torch.rl.agent.StopAtEpisodeBoundary`).
        In a parameter-noise episode no OU noise is passed (nor reset) by SB3's loop."""
        return super().collect_rollouts(
            env,
            callback=callback,
            train_freq=train_freq,
            replay_buffer=replay_buffer,
            action_noise=None if self.exploration == "param" else action_noise,
            learning_starts=learning_starts,
            log_interval=log_interval,
        )

    # ------------------------------------------------------------------ state for checkpoints
    def exploration_state(self) -> dict[str, Any]:
        """The exploration state as tensors / plain data (checkpoints)."""
        pn = self.parameter_noise
        st: dict[str, Any] = {
            "exploration": self.exploration,
            "switch_episode": -1 if self.switch_episode is None else int(self.switch_episode),
            "successes": torch.tensor(self.episode_successes, dtype=torch.bool),
            "history": json.dumps(self.noise_history),
            "sigma": float("nan") if pn is None else pn.sigma,
            "last_distance": float("nan") if pn is None else pn.last_distance,
            "noise_gen": self._noise_gen.get_state() if self._noise_gen is not None else torch.zeros(0),
            "episode_start": bool(self._episode_start),
        }
        if self.perturbed_actor is not None:
            st["perturbed_actor"] = {k: v.clone() for k, v in self.perturbed_actor.state_dict().items()}
        if isinstance(self.action_noise, OrnsteinUhlenbeckActionNoise):
            st["ou_prev"] = torch.from_numpy(np.asarray(self.action_noise.noise_prev, float).copy())
        return st

    def load_exploration_state(self, st: Mapping[str, Any]) -> None:
        """Restore :meth:`exploration_state`."""
        self.exploration = str(st["exploration"])
        self.switch_episode = None if int(st["switch_episode"]) < 0 else int(st["switch_episode"])
        self.episode_successes = [bool(x) for x in st["successes"].tolist()]
        self.noise_history = [tuple(x) for x in json.loads(st["history"])]  # type: ignore[misc]
        if self.parameter_noise is not None:
            self.parameter_noise.sigma = float(st["sigma"])
            self.parameter_noise.last_distance = float(st["last_distance"])
        if self._noise_gen is not None and st["noise_gen"].numel():
            self._noise_gen.set_state(st["noise_gen"])
        self._episode_start = bool(st["episode_start"])
        if "perturbed_actor" in st:
            pert = copy.deepcopy(self.actor)
            pert.load_state_dict(st["perturbed_actor"])
            pert.requires_grad_(False)
            self.perturbed_actor = pert
        if "ou_prev" in st and isinstance(self.action_noise, OrnsteinUhlenbeckActionNoise):
            self.action_noise.noise_prev = st["ou_prev"].numpy().copy()


# ---------------------------------------------------------------------------------------------------
# Config and experiment method
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DDPGConfig(AgentConfig):
    """DDPG hyper-parameters (seed 002 sec. IV-C defaults, see the module docstring) and run settings.

    :param critic_learning_rate / actor_learning_rate / gamma / tau / buffer_size / batch_size:
        Algorithm 1 and sec. IV-C (one batch size for both networks).
    :param hidden_sizes: actor and critic hidden layers. :param optimizer: ``adam`` / ``rmsprop`` /
        ``sgd`` (Fig. 19). :param actor_layer_norm: layer norm in the actor (None: when parameter noise
        is on).
    :param learning_starts: env steps of uniform random actions before the first update.
    :param train_freq_steps / gradient_steps: updates per env step (Algorithm 1: one).
    :param ou_sigma / ou_theta / ou_dt: the OU process (SB3's [-1, 1] action scale).
    :param parameter_noise: use the switch to parameter noise; :param param_sigma /
        param_target_distance / param_factor: :class:`ParameterNoise`;
        :param switch_window / switch_success_rate / switch_max_episodes: :class:`ExplorationSwitch`.
    :param state_features / grid: :class:`StateTransform`.
    :param timeout_is_terminal: the episode's end at ``step_max`` (gymnasium's ``truncated``) is
        terminal in the critic's target (``y = r``): seed 002 pays eq. 6's failure reward there and
        eq. 3's return ends there. False: SB3's default, a timeout bootstrapped through (``y = r +
        gamma Q'``), right for a time limit that is not part of the task; with the end reward it
        values a timed-out episode above the same failure one step earlier (issue 16's diagnosis).
    :param n_critics / policy_delay / target_policy_noise / target_noise_clip: TD3's corrections
        (Fujimoto et al. 2018: the minimum of ``n_critics`` target critics, the actor and the targets
        updated every ``policy_delay`` critic updates, clipped Gaussian noise on the target action,
        SB3's [-1, 1] scale), for the variant ``ddpg_td3``; the defaults (1, 1, 0, 0) are DDPG
        (Algorithm 1; SB3's DDPG draws its zero-clipped target noise as before).
    :param device / torch_threads / log_dir / log_formats / progress / checkpoint_dir /
        checkpoint_every / resume / eval_every: the run settings of :class:`lfd_torch.rl.agent.AgentConfig`.
    """

    AT_LEAST_ONE: ClassVar[tuple[str, ...]] = (
        "batch_size",
        "buffer_size",
        "train_freq_steps",
        "switch_window",
    )

    critic_learning_rate: float = 1e-4
    actor_learning_rate: float = 1e-5
    gamma: float = 0.9
    tau: float = 0.001
    buffer_size: int = 20_000
    batch_size: int = 64
    hidden_sizes: tuple[int, ...] = (300, 200)
    optimizer: str = "adam"
    actor_layer_norm: bool | None = None
    learning_starts: int = 64
    train_freq_steps: int = 1
    gradient_steps: int = 1
    ou_sigma: float = 0.3
    ou_theta: float = 0.15
    ou_dt: float = 0.05
    parameter_noise: bool = True
    param_sigma: float = 0.01
    param_target_distance: float = 0.1
    param_factor: float = 1.01
    switch_window: int = 10
    switch_success_rate: float = 0.5
    switch_max_episodes: int | None = 300
    state_features: str = "all"
    grid: float = 0.001
    timeout_is_terminal: bool = True
    n_critics: int = 1
    policy_delay: int = 1
    target_policy_noise: float = 0.0
    target_noise_clip: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.n_critics >= 1 and self.policy_delay >= 1):
            raise ValueError("DDPGConfig.n_critics and policy_delay must be >= 1")
        if not (self.target_policy_noise >= 0 and self.target_noise_clip >= 0):
            raise ValueError("DDPGConfig.target_policy_noise and target_noise_clip must be >= 0")
        if not (self.critic_learning_rate > 0 and self.actor_learning_rate > 0):
            raise ValueError("DDPGConfig learning rates must be > 0")
        if self.optimizer not in _OPTIMIZERS:
            raise ValueError(
                f"DDPGConfig.optimizer must be one of {list(_OPTIMIZERS)}, got {self.optimizer!r}"
            )
        if self.state_features not in STATE_FEATURES:
            raise ValueError(f"DDPGConfig.state_features must be one of {list(STATE_FEATURES)}")
        if not (self.ou_sigma >= 0 and self.ou_theta >= 0 and self.ou_dt > 0):
            raise ValueError("DDPGConfig OU settings need sigma >= 0, theta >= 0, dt > 0")
        if not 0.0 <= self.switch_success_rate <= 1.0:
            raise ValueError(
                f"DDPGConfig.switch_success_rate must be in [0, 1], got {self.switch_success_rate}"
            )

    @property
    def layer_norm(self) -> bool:
        """Whether the actor has layer norm (``actor_layer_norm``, default: with parameter noise)."""
        return self.parameter_noise if self.actor_layer_norm is None else bool(self.actor_layer_norm)

    def sb3_kwargs(self, action_dim: int) -> dict[str, Any]:
        """Keyword arguments of :class:`DDPG` (every SB3 setting set explicitly)."""
        kw: dict[str, Any] = {
            "learning_rate": self.critic_learning_rate,
            "actor_learning_rate": self.actor_learning_rate,
            "buffer_size": self.buffer_size,
            "learning_starts": self.learning_starts,
            "batch_size": self.batch_size,
            "tau": self.tau,
            "gamma": self.gamma,
            "train_freq": (self.train_freq_steps, "step"),
            "gradient_steps": self.gradient_steps,
            "action_noise": OrnsteinUhlenbeckActionNoise(
                np.zeros(action_dim), np.full(action_dim, self.ou_sigma), theta=self.ou_theta, dt=self.ou_dt
            ),
            "policy_kwargs": {
                "n_critics": self.n_critics,
                "net_arch": list(self.hidden_sizes),
                "activation_fn": nn.ReLU,
                "optimizer_class": _OPTIMIZERS[self.optimizer],
            },
            "replay_buffer_kwargs": {"handle_timeout_termination": not self.timeout_is_terminal},
            "device": self.device,
        }
        if self.parameter_noise:
            kw["parameter_noise"] = ParameterNoise(
                self.param_sigma, self.param_target_distance, self.param_factor
            )
            kw["switch"] = ExplorationSwitch(
                self.switch_window, self.switch_success_rate, self.switch_max_episodes, True
            )
        return kw


_OPTIMIZERS: Mapping[str, type[torch.optim.Optimizer]] = {
    "adam": torch.optim.Adam,
    "rmsprop": torch.optim.RMSprop,
    "sgd": torch.optim.SGD,
}


class DDPGAgent(SB3Agent):
    """Seed 002's pose-adjustment skill as an experiment method (see the module docstring).

    The life cycle (``begin_run``, ``learn`` in SB3's loop with one training record per episode,
    progress bar, logs, periodic evaluation, checkpoints and resume) is
    :class:`lfd_torch.rl.agent.SB3Agent`'s; this class builds the :class:`DDPG` model, transforms
    the state (:class:`StateTransform`) for training and for :meth:`act`, adds the exploration to
    each training record and keeps the exploration state in its checkpoints. :meth:`act` is the
    **unperturbed** actor (``predict``, deterministic): the one that is evaluated.

    :param config: :class:`DDPGConfig` or a mapping of its fields (partial overrides keep defaults).
    :param seed: run seed. :param name: the method name in the records.
    """

    config_class = DDPGConfig
    extension_prefix = "ddpg"
    #: the SB3 algorithm class :meth:`_make_model` builds (a variant names its subclass of :class:`DDPG`)
    model_class: ClassVar[type[DDPG]] = DDPG
    config: DDPGConfig
    model: DDPG | None

    def __init__(
        self, config: DDPGConfig | Mapping[str, Any] | None = None, *, seed: int = 0, name: str = "ddpg"
    ) -> None:
        super().__init__(config, seed=seed, name=name)
        self.transform = StateTransform(self.config.state_features, self.config.grid)

    def env_requirements(self) -> EnvRequirements:
        """Seed 002's MDP: joint-offset actions (eq. 2), the 26-d state (eq. 1)."""
        return EnvRequirements(action_mode="joint_delta", env_kwargs={"observation_mode": "multimodal26"})

    def _make_model(self, env: gym.Env) -> DDPG:
        """:class:`DDPG` on the tracked env behind the state transform and SB3's ``Monitor``."""
        cfg = self.config
        wrapped = Monitor(_StateWrapper(self.tracker, self.transform))
        policy: Any = LayerNormTD3Policy if cfg.layer_norm else "MlpPolicy"
        model = self.model_class(
            policy, wrapped, seed=self.seed, verbose=0, **cfg.sb3_kwargs(int(env.action_space.shape[0]))
        )
        model.policy_delay = cfg.policy_delay  # SB3's TD3.train reads these (DDPG: 1, clip 0)
        if cfg.target_policy_noise > 0:
            model.target_policy_noise = cfg.target_policy_noise
            model.target_noise_clip = cfg.target_noise_clip
        return model

    def annotate_record(self, rec: EpisodeRecord) -> None:
        """Each training record's ``metrics`` gain ``param_noise`` (1 in a parameter-noise episode),
        ``sigma`` and ``noise_distance`` (the measured actor distance at the episode start)."""
        m = self.model
        if m is None or not m.noise_history:
            return
        i = min(rec.episode, len(m.noise_history) - 1)
        kind, sigma, dist = m.noise_history[i]
        rec.metrics["param_noise"] = 1.0 if kind == "param" else 0.0
        rec.metrics["sigma"] = float(sigma)
        rec.metrics["noise_distance"] = float(dist)

    def reset(self, context: EpisodeContext) -> None:
        """Nothing to plan (the traces start here); the base position for the state transform."""
        super().reset(context)
        self._base_xy = np.asarray(context.env.unwrapped.fixture_pos[:2], float).copy()

    def policy_input(self, obs: np.ndarray) -> np.ndarray:
        """The state transform of the 26-d state around the episode's base position: :meth:`act`
        is the unperturbed actor's action on it (joint offsets [rad], in the env's action box)."""
        base = getattr(self, "_base_xy", None)
        if base is None:
            env = getattr(self, "_env", None)
            base = np.zeros(2) if env is None else env.unwrapped.fixture_pos[:2]
        return self.transform(obs, base)

    def act_on(self, env: Any, state: np.ndarray) -> np.ndarray:
        """The unperturbed actor's action for ``state`` (26,) in ``env`` (a snap-fit env whose base
        position the state transform uses), outside the runner (e.g. the full assembly)."""
        self._base_xy = np.asarray(env.unwrapped.fixture_pos[:2], float).copy()
        return self.act(state)

    def run_plots(self, output_dir: Path, traces: Mapping[str, Sequence[Any]]) -> list[Path]:
        """``episode_traces.png`` (one evaluation episode's force / depth traces) and
        ``exploration.png`` (sigma and the measured actor distance per training episode)."""
        from lfd_torch.rl.plots import plot_evaluation_traces

        out = Path(output_dir)
        paths = plot_evaluation_traces(traces, out / "episode_traces.png", self.name)
        if self.model is not None and self.model.noise_history:
            paths.append(
                _plot_exploration(self.model, out / "exploration.png", f"{self.name}, seed {self.seed}")
            )
        return paths

    def _extensions(self) -> dict[str, Any]:
        """``results.json``'s method extension: the switch episode and the noise history
        (:meth:`run_extensions` adds the per-episode wall-time split and the config)."""
        m = self.model
        return {
            "ddpg_switch_episode": None if m is None else m.switch_episode,
            "ddpg_noise_history": [] if m is None else [list(x) for x in m.noise_history],
        }

    def _checkpoint_extra(self) -> dict[str, Any]:
        """The exploration state (:meth:`DDPG.exploration_state`)."""
        assert self.model is not None
        return {"exploration": self.model.exploration_state()}

    def _restore_extra(self, agent_state: Mapping[str, Any]) -> None:
        assert self.model is not None
        self.model.load_exploration_state(agent_state["exploration"])


def _plot_exploration(model: DDPG, path: Path, title: str) -> Path:
    """Sigma and the measured actor distance per training episode, the switch marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lfd_torch.eval.plots import save_figure

    h = model.noise_history
    ep = np.arange(len(h))
    sig = np.array([x[1] for x in h], float)
    dist = np.array([x[2] for x in h], float)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.plot(ep, sig, label="sigma (parameter noise)")
    ax.plot(ep, dist, ".", label="actor distance d")
    if model.parameter_noise is not None:
        ax.axhline(model.parameter_noise.target_distance, color="k", lw=0.8, ls="--", label="target delta")
    if model.switch_episode is not None:
        ax.axvline(
            model.switch_episode,
            color="r",
            lw=0.8,
            label=f"OU -> parameter noise (ep {model.switch_episode})",
        )
    ax.set_xlabel("training episode")
    ax.set_title(title)
    ax.legend(fontsize=7)
    return save_figure(fig, path)
