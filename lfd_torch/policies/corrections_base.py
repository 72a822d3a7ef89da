"""The episode life cycle that seed 001's two correction policies share (Algorithm 1, sec. II-C).

:class:`CorrectionLoopPolicy` is the base of the joint-space
:class:`~lfd_torch.policies.corrections.CorrectionGMMPolicy` and the target-frame
:class:`~lfd_torch.policies.corrections_tp.CorrectionTPGMMPolicy`. It holds what does not depend on
the model:

* ``learn``: fit, then training episodes at the demonstrated receptacle pose (the
  ``insert_rotate_start`` starts; their seeds, the operator's and the re-demonstrations' belong to the
  run: :class:`RunSeeds`) through
  :func:`~lfd_torch.eval.rollout.run_episode`; after an unexpected collision (or, with
  ``correct_not_seated``, any other failure, at :func:`stop_point`) the simulated
  :class:`~lfd_torch.policies.corrections.Operator` gives the corrected joints and the subclass adds
  one Gaussian (:meth:`_add_operator_correction`); another strategy than ``"correction"`` / ``"none"``
  goes to :meth:`_revise` (the joint-space re-demonstration). Until an episode has no collision, or
  ``max_corrections`` (or ``budget.episodes`` / ``budget.env_steps``) are spent;
* playing a plan: ``act`` (the episode's plan at the env step), ``done``, ``x_at`` (the decaying
  variable of a step), ``observe`` (the first unexpected collision's step and ``x~``);
* the records: ``episode_metrics`` (``corrections_used``, ``collision_x``, ``collision_step``,
  ``demonstrations_used``, the subclass's :meth:`_extra_metrics`, ``demonstrated_points``,
  ``n_components``, ``bic_k``), ``episode_extras`` (the collision's phase, reason and normal force),
  ``episode_trace`` (the part tip per step, fixture frame) and ``run_extensions`` (config, K, joint 3,
  the template duration, the corrections, then :meth:`_extra_extensions`).

A subclass sets ``cfg`` (with ``strategy``, ``max_corrections``, ``train_seed``,
``correct_not_seated``, ``operator``), ``name`` and implements ``fit``, ``reset`` (which sets
``n_plan``, ``_episode_plan`` (n_plan, A) and calls :meth:`_begin_episode`), ``_n_components``,
:meth:`_add_operator_correction` and :meth:`_after_training_episode`.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from lfd_torch.data import DemonstrationSet
from lfd_torch.eval.method import Budget, Method, Observation, RecordCallback, RunContext, Transition

__all__ = ["CorrectionLoopPolicy", "RunSeeds", "stop_point", "build_policy_config"]


@dataclass(frozen=True)
class RunSeeds:
    """The seeds of one run's training draws; each belongs to the run (the demonstration set).

    Until issue 13's 20-set rerun the run seed was left out of all three: every demonstration set and
    method drew the same training starts, operator noise and wrong corrections (the first correction
    was wrong in every set at the default 10 %) and the same re-demonstrations.

    :ivar operator: ``(train_seed + 17, run_seed)``, the :class:`~lfd_torch.policies.corrections.Operator`'s
        generator.
    :ivar train_starts: the base of the training starts, ``train_seed + 10_000 * run_seed + 5_000``
        (start ``i`` resets with base + i; the evaluation conditions use ``100_000 + 10_000 *``
        ``run_seed + 60_000 / 80_000 + i``, so the two never meet for fewer than 5000 starts).
    :ivar redemo_base: re-demonstration ``i``'s teacher seed is ``redemo_base + 1000 * i``,
        ``redemo_base = redemo_seed + run_seed`` (a failed attempt adds 100_000: apart for run seeds
        below 1000).
    """

    operator: tuple[int, int]
    train_starts: int
    redemo_base: int

    @classmethod
    def of(cls, train_seed: int, redemo_seed: int, run_seed: int) -> RunSeeds:
        s = int(run_seed)
        if not 0 <= s < 1000:
            raise ValueError(f"the corrections policies' run seed must be in [0, 1000), got {run_seed!r}")
        return cls((int(train_seed) + 17, s), int(train_seed) + 10_000 * s + 5_000, int(redemo_seed) + s)

    def redemo(self, i: int) -> int:
        """Teacher seed of the ``i``-th re-demonstration."""
        return self.redemo_base + 1000 * int(i)


def stop_point(n_steps: int, failure_reason: str, x_at: Callable[[int], float]) -> dict[str, Any]:
    """Where to correct an episode that failed without an unexpected collision: at the last
    commanded env step ``n_steps - 1`` (0-based, as a collision's ``policy_step``), ``x~ = x_at`` of it.

    An abort (``excessive_force``) stops the robot mid-plan, and the operator corrects the pose it
    stands in, so ``x~`` is the abort's; for ``not_seated`` the plan ran to its end, ``x~ = 1``.

    :returns: the policy's collision entry ``{"step", "x", "event", "not_seated"}``.
    """
    step = max(0, int(n_steps) - 1)
    return {"step": step, "x": float(x_at(step)), "event": {}, "not_seated": failure_reason == "not_seated"}


def build_policy_config(config_cls: type, params: Mapping[str, Any], what: str) -> Any:
    """``config_cls(**params)`` with ``operator`` given as a mapping of
    :class:`~lfd_torch.policies.corrections.OperatorConfig` fields and ``ks`` as any sequence.

    :param what: the options' name in the error (``"corrections"``, ``"TP corrections"``).
    :raises TypeError: an unknown option or operator option, named with the known ones.
    """
    from lfd_torch.policies.corrections import OperatorConfig

    names = {f.name for f in fields(config_cls)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise TypeError(f"unknown {what} option(s) {unknown}; the options are {sorted(names)}")
    p = dict(params)
    if "operator" in p and not isinstance(p["operator"], OperatorConfig):
        op = dict(p["operator"] or {})
        onames = {f.name for f in fields(OperatorConfig)}
        bad = sorted(set(op) - onames)
        if bad:
            raise TypeError(f"unknown operator option(s) {bad}; the options are {sorted(onames)}")
        p["operator"] = OperatorConfig(**op)
    if "ks" in p:
        p["ks"] = tuple(int(k) for k in p["ks"])
    return config_cls(**p)


class CorrectionLoopPolicy(Method):
    """Algorithm 1's loop around a subclass's model (module docstring)."""

    cfg: Any
    name: str
    #: the policy's name in messages ("corrections", "TP corrections")
    what = "corrections"

    def __init__(self) -> None:
        self.bic_k: int | None = None
        self.corrections: list[Any] = []  # CorrectionEvent per correction
        self.demos: DemonstrationSet | None = None
        self.data_x: np.ndarray | None = None  # (M, N, D) the fitted points, x first
        self.template_duration = 0.0
        self.joint3 = 0.0
        self.n_plan = 0
        self._episode_plan: np.ndarray | None = None  # (n_plan, A) the episode's actions
        self._env: Any = None
        self._collision: dict[str, Any] | None = None
        self._step = 0
        self._last_wrong = False
        self._tips: list[np.ndarray] = []
        self._run_seed = 0  # the run seed of the records (RunContext.seed when the runner gives one)

    def begin_run(self, run: RunContext) -> None:
        self._run_seed = int(run.seed)

    # ------------------------------------------------------------------ what a subclass provides
    @abstractmethod
    def fit(self, demos: DemonstrationSet) -> CorrectionLoopPolicy:
        """Fit the model to the demonstrations (and start a new model history)."""

    @abstractmethod
    def _n_components(self) -> int:
        """K of the model now (the fitted ones and the added ones)."""

    @abstractmethod
    def _add_operator_correction(self, env: Any, event: Any, y_joints: np.ndarray) -> None:
        """Add one Gaussian (eq. 6-8) for the operator's corrected joints ``y_joints`` (7,) at
        ``event.x_tilde``; the env stands in the collision pose."""

    def _after_training_episode(self, trace: Any, env: Any) -> None:
        """Keep what the plots need of a training episode (``trace``: its
        :class:`~lfd_torch.eval.rollout.EpisodeTrace`)."""

    def _revise(self, episode: int, demonstrations: DemonstrationSet) -> None:
        """A strategy other than ``"correction"`` / ``"none"`` after a failed training episode."""
        raise ValueError(f"{type(self).__name__} has no strategy {self.cfg.strategy!r}")

    def _extra_metrics(self) -> dict[str, float]:
        """Metrics between ``demonstrations_used`` and ``demonstrated_points`` (none by default)."""
        return {}

    def _extra_extensions(self) -> dict[str, Any]:
        """Entries of ``run_extensions`` after ``corrections`` (none by default)."""
        return {}

    # ------------------------------------------------------------------ policy reinforcement (sec. II-C)
    def learn(
        self,
        env_factory: Callable[[], Any],
        demonstrations: DemonstrationSet | None,
        budget: Budget,
        callbacks: Sequence[RecordCallback] = (),
    ) -> list[Any]:
        """Fit, then roll out -> abort at the collision -> correct -> re-plan (module docstring)."""
        from lfd_torch.eval.conditions import insert_rotate_specs
        from lfd_torch.eval.rollout import run_episode
        from lfd_torch.policies.corrections import Operator

        if demonstrations is None:
            raise ValueError(f"the {self.what} policy needs demonstrations (dataset.source must not be none)")
        c = self.cfg
        self.fit(demonstrations)
        env = env_factory()
        records = []
        try:
            self.run_seeds = seeds = RunSeeds.of(c.train_seed, getattr(c, "redemo_seed", 0), self._run_seed)
            operator = (
                Operator(env, c.operator, seed=seeds.operator, joint3=self.joint3)
                if c.strategy == "correction"
                else None
            )
            n_max = 1 if c.strategy == "none" else c.max_corrections + 1
            if budget.episodes is not None:
                n_max = min(n_max, int(budget.episodes))
            specs = insert_rotate_specs(env, "train", n_max, seeds.train_starts, joint3=self.joint3)
            steps = 0
            for i, spec in enumerate(specs):
                self._last_wrong = False
                tr = run_episode(env, self, spec, seed=self._run_seed, stage="train", settle_time=0.5)
                rec = tr.record
                steps += rec.n_steps
                self._after_training_episode(tr, env)
                if self._collision is None and not rec.success and c.correct_not_seated:
                    # failed without a collision: corrected where the robot stopped (stop_point)
                    self._collision = stop_point(rec.n_steps, rec.failure_reason, self.x_at)
                more = (
                    self._collision is not None
                    and i + 1 < len(specs)
                    and (budget.env_steps is None or steps < budget.env_steps)
                )
                if more and c.strategy == "correction":
                    assert operator is not None
                    y, ev = operator.correct(self._collision["x"], i)
                    self._last_wrong = ev.wrong
                    self.corrections.append(ev)
                    self._add_operator_correction(env, ev, y)
                elif more and c.strategy != "none":
                    self._revise(i, demonstrations)
                rec.metrics["operator_wrong"] = float(self._last_wrong)
                records.append(rec)
                for cb in callbacks:
                    cb(rec)
                if not more:
                    break
        finally:
            env.close()
        return records

    # ------------------------------------------------------------------ acting
    def _begin_episode(self, env: Any) -> None:
        """Per-episode state (call at the end of ``reset``, after the plan is set)."""
        self._env = env
        self._collision = None
        self._step = 0
        self._tips = [env.part_in_fixture().copy()]

    def x_at(self, step: int) -> float:
        """The decaying variable commanded at env step ``step`` (0-based)."""
        return float(min(step, self.n_plan - 1) / (self.n_plan - 1))

    def act(self, observation: Observation) -> np.ndarray:
        assert self._episode_plan is not None
        self._step = observation.step
        return self._episode_plan[min(observation.step, self.n_plan - 1)]

    @property
    def done(self) -> bool:
        return self._step >= self.n_plan - 1

    def observe(self, transition: Transition) -> None:
        info = transition.next_observation.info
        if self._env is not None:
            self._tips.append(self._env.part_in_fixture().copy())
        fc = info.get("first_collision")
        if fc is not None and self._collision is None:
            self._collision = {
                "step": int(fc["policy_step"]),
                "x": self.x_at(int(fc["policy_step"])),
                "event": fc,
            }

    # ------------------------------------------------------------------ records
    def episode_metrics(self) -> dict[str, float]:
        col = self._collision
        return {
            "corrections_used": float(len(self.corrections)),
            "collision_x": float("nan") if col is None else col["x"],
            "collision_step": float("nan") if col is None else float(col["step"]),
            "demonstrations_used": float(0 if self.demos is None else len(self.demos)),
            **self._extra_metrics(),
            "demonstrated_points": float(0 if self.demos is None else sum(len(d) for d in self.demos)),
            "n_components": float(self._n_components()),
            "bic_k": float(self.bic_k or 0),
        }

    def episode_extras(self) -> dict[str, Any]:
        col = self._collision
        if col is None:
            return {}
        ev = col["event"]
        return {
            "collision_phase": ev.get("phase", ""),
            "collision_reason": ev.get("reason", ""),
            "collision_normal_force": ev.get("normal_force", float("nan")),
        }

    def episode_trace(self) -> dict[str, Any]:
        return {"tips": np.asarray(self._tips, float)}

    def run_extensions(self) -> dict[str, Any]:
        from lfd_torch.policies.corrections import _jsonable

        return {
            "config": _jsonable(asdict(self.cfg)),
            "bic_k": self.bic_k,
            "joint3": self.joint3,
            "template_duration_s": self.template_duration,
            "corrections": [asdict(e) for e in self.corrections],
            **self._extra_extensions(),
        }
