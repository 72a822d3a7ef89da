r"""The one interface every method family implements: LfD policies, interactive corrections, RL agents.

The experiment runner (:mod:`lfd_torch.eval.pipeline`) and the episode runner
(:func:`lfd_torch.eval.rollout.run_episode`) know a method only through this class::

    method.env_requirements()                                 # -> EnvRequirements: the env is built from it
    method.begin_run(RunContext(output_dir, seed, evaluate, every))  # artefact folder; periodic eval
    method.learn(env_factory, demonstrations, budget, callbacks)   # LfD: fit; corrections: roll out ->
                                                              # operator -> re-plan; RL: interact, update
    method.reset(context) ; method.act(observation) -> action # one run_episode for all of them
    method.observe(transition) ; method.end_episode(record)   # no-op defaults
    method.done / method.stop_reason / method.diagnostics() / method.episode_metrics()

* ``act`` returns an element of ``env.action_space`` (numpy); what the action means is between the
  method and the env mode it declared (``EnvRequirements.action_mode``). The LfD policies turn their
  impedance command into the PCB env's 14-d pose action through their own adapter
  (:mod:`lfd_torch.policies.adapters`); the runner knows nothing about stiffness or plans.
* ``done``: the method has finished (e.g. the plan's last point is reached); the runner repeats the
  action of that step for the env's ``settle_time`` (counted from that step) and then judges the
  episode -- a method with incremental actions (the ``"delta"`` mode) returns a zero increment there.
  ``stop_reason``: the method stops the motion and fails the episode with that reason (e.g.
  ``"wrench_band"``, ``"plan_error"``).
* ``learn`` returns the ordered training records (``stage="train"``, see
  :class:`~lfd_torch.eval.results.EpisodeRecord`); each is also passed to every callback as soon as it
  exists (the experiment logs it for resuming). Training roll-outs of a correction method go through
  the same :func:`~lfd_torch.eval.rollout.run_episode` with ``stage="train"``; an RL agent may train
  inside its library's loop if it turns each episode into the same record.

A new method in a few lines (a constant-action baseline on an env whose default action mode fits)::

    import numpy as np
    from lfd_torch.eval.method import EpisodeContext, Method, Observation

    class HoldStill(Method):
        name = "hold_still"

        def reset(self, context: EpisodeContext) -> None:
            self._action = np.zeros(context.env.action_space.shape)

        def act(self, observation: Observation) -> np.ndarray:
            return self._action

Registered for the experiments with ``method=custom method.name=hold_still
method.target=my_package.module:HoldStill``.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import gymnasium

    from lfd_torch.data import DemonstrationSet
    from lfd_torch.eval.results import EpisodeRecord

__all__ = [
    "Budget",
    "EnvRequirements",
    "EpisodeContext",
    "Method",
    "Observation",
    "RecordCallback",
    "RunContext",
    "Transition",
]

#: called with every training record as soon as it exists
RecordCallback = Callable[["EpisodeRecord"], None]


@dataclass(frozen=True)
class EnvRequirements:
    """What a method needs from the env; the experiment builds the env from it.

    :ivar action_mode: the task's action mode (e.g. ``"pose"`` for the LfD policies on the PCB task,
        ``"force"`` for the peg's wrench actions); None = the task's default.
    :ivar env_kwargs: further :class:`~lfd_torch.sim.tasks.base.TaskConfig` overrides the method needs
        (e.g. ``{"observation_mode": "hole_state"}``); they must not contradict the experiment's env
        config (:func:`lfd_torch.eval.pipeline.make_env` raises on a conflict).
    """

    action_mode: str | None = None
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)


@dataclass
class Observation:
    """What :meth:`Method.act` sees: the env's own observation and ``info``, untouched.

    :ivar obs: the env's observation (its ``observation_mode``; e.g. the PCB default (33,) vector).
    :ivar info: the env's ``info`` of the reset or of the last step.
    :ivar step: env steps taken in this episode so far.
    :ivar time_s: ``step * env.dt`` [s].
    """

    obs: Any
    info: dict[str, Any]
    step: int
    time_s: float


@dataclass
class EpisodeContext:
    """What :meth:`Method.reset` sees at the start of an episode (after ``env.reset``).

    :ivar env: the (unwrapped) env; a method may read the task's frames from it (e.g. the PCB env's
        ``initial_pose``, ``goal_pos``, ``goal_quat``) but must not step it.
    :ivar observation: the reset's observation.
    :ivar condition: the evaluation condition (or ``"train"`` for training roll-outs).
    :ivar episode: index within the condition. :ivar seed: the run seed.
    :ivar reset_options: the options the env was reset with. :ivar stage: ``"train"`` or ``"eval"``.
    """

    env: gymnasium.Env
    observation: Observation
    condition: str
    episode: int
    seed: int
    reset_options: dict[str, Any]
    stage: str = "eval"


@dataclass
class Transition:
    """One env step, given to :meth:`Method.observe` right after ``env.step``."""

    observation: Observation
    action: np.ndarray
    reward: float
    next_observation: Observation
    terminated: bool
    truncated: bool


@dataclass(frozen=True)
class RunContext:
    """What :meth:`Method.begin_run` gets from the experiment runner.

    :ivar output_dir: the run directory (Hydra's ``runtime.output_dir``); a method writes its own
        artefacts below it (e.g. ``output_dir / "logs"``, ``output_dir / "checkpoints"``).
    :ivar seed: the run seed.
    :ivar evaluate: ``evaluate(n_train_episodes)`` rolls out the run's evaluation-during-training
        episodes with the method as it is now and returns their records (``stage="eval"``); None when
        the experiment configures none (``eval.periodic.condition`` unset).
    :ivar evaluate_every: call ``evaluate`` after every this many training episodes.
    """

    output_dir: Path
    seed: int
    evaluate: Callable[[int], list[EpisodeRecord]] | None = None
    evaluate_every: int = 10


@dataclass(frozen=True)
class Budget:
    """A learning budget; None = unlimited. A method stops learning when any limit is reached.

    :ivar episodes: training episodes. :ivar env_steps: env steps. :ivar wall_s: wall-clock seconds.
    """

    episodes: int | None = None
    env_steps: int | None = None
    wall_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("episodes", "env_steps", "wall_s"):
            v = getattr(self, name)
            if v is not None and not v >= 0:
                raise ValueError(f"Budget.{name} must be >= 0 or None, got {v!r}")


class Method(abc.ABC):
    """Base class of every method the experiments compare (module docstring).

    ``name`` goes into the results. Only :meth:`reset` and :meth:`act` are required; every other hook
    has a default that does nothing (no learning stage, never done, no diagnostics).
    """

    name: str = "method"

    def env_requirements(self) -> EnvRequirements:
        """The env this method runs in (default: the task's default action / observation mode)."""
        return EnvRequirements()

    def begin_run(self, run: RunContext) -> None:  # noqa: B027 - a no-op default by design
        """Called by the runner before :meth:`learn` (see the module docstring; default: nothing)."""

    def learn(
        self,
        env_factory: Callable[[], gymnasium.Env],
        demonstrations: DemonstrationSet | None,
        budget: Budget,
        callbacks: Sequence[RecordCallback] = (),
    ) -> list[EpisodeRecord]:
        """Learn before the evaluation (default: nothing to learn, no training records).

        :param env_factory: builds a fresh env with this method's requirements (the caller closes it
            when the experiment ends only for envs it built itself: close what you make).
        :param demonstrations: the experiment's demonstrations, or None when it has none.
        :param budget: limits of the learning stage.
        :param callbacks: each is called with every training record, in order, as soon as it exists.
        :returns: the ordered training records (``stage="train"``).
        """
        return []

    @abc.abstractmethod
    def reset(self, context: EpisodeContext) -> None:
        """Start an episode (LfD policies plan here)."""

    @abc.abstractmethod
    def act(self, observation: Observation) -> np.ndarray:
        """The action for ``observation``: an element of ``context.env.action_space``."""

    @property
    def done(self) -> bool:
        """The method has finished the episode (the runner settles, then judges it)."""
        return False

    @property
    def stop_reason(self) -> str | None:
        """Set when the method stops the motion; the episode fails with this reason."""
        return None

    def diagnostics(self) -> dict[str, float]:
        """Numbers of the last :meth:`act` (the record keeps their max and last value in ``extras``)."""
        return {}

    def observe(self, transition: Transition) -> None:  # noqa: B027 - a no-op default by design
        """Called after every env step of an episode (:func:`~lfd_torch.eval.rollout.run_episode`)."""

    def end_episode(self, record: EpisodeRecord) -> None:  # noqa: B027 - a no-op default by design
        """Called with the finished episode's record."""

    def episode_metrics(self) -> dict[str, float]:
        """Method-specific numbers of the episode that just ended (-> ``record.metrics``, aggregated by
        the compare step), e.g. ``generated_path_length``, ``corrections_used``."""
        return {}

    def episode_extras(self) -> dict[str, Any]:
        """Further JSON-able per-episode values of the episode that just ended (-> ``record.extras``;
        not aggregated), e.g. a plan error's message."""
        return {}

    def episode_trace(self) -> dict[str, Any]:
        """Arrays of the episode that just ended for the run's plots (kept in memory, not written),
        e.g. ``{"generated": (T, 3) planned positions}`` of an LfD plan."""
        return {}

    def run_plots(self, output_dir: Path, traces: Mapping[str, Sequence[Any]]) -> list[Path]:
        """Write the method's own plots of the run into ``output_dir`` (default: none).

        :param traces: per evaluation condition, the :class:`~lfd_torch.eval.rollout.EpisodeTrace` s
            the runner kept (``.record``, ``.data`` = :meth:`episode_trace`).
        :returns: the files written.
        """
        return []

    def run_extensions(self) -> dict[str, Any]:
        """Run-level JSON-able data for ``results.json``'s ``extensions["method"]`` (default: none),
        e.g. an RL agent's per-episode losses and wall-time split."""
        return {}
