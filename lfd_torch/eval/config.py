"""Structured configs of the experiments: dataclasses registered in Hydra's ConfigStore.

The root YAML (``conf/config.yaml``, installed as ``lfd_torch/conf``) lists ``experiment_schema`` first
in its defaults, so every composed config is merged into :class:`ExperimentConfig`: an unknown key (a
typo) or a value of the wrong type is an error at composition time, before anything runs.

Method-specific hyper-parameters live in ``method.params`` (a free-form mapping passed as keyword
arguments to :func:`lfd_torch.policies.make_policy`, which rejects unknown names); everything else is
typed here.

Values are checked by :func:`validate_config`, the first thing every run does (before demonstrations
are recorded): each dataclass's ``__post_init__`` checks its ranges (``seed >= 0``, known
``eval.conditions``, counts ``>= 0``, ...), and ``method.params`` is built into the method's policy
config dataclass, whose own checks run too (``band.beta > 0``, ...). The ``ValueError`` starts with
the full key, e.g. ``eval.conditions has unknown condition(s) ['retreival']; known: ...``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from lfd_torch.policies.config import require, require_non_negative, require_positive

__all__ = [
    "CONDITIONS",
    "EnvConfig",
    "DatasetConfig",
    "MethodConfig",
    "EvalConfig",
    "PeriodicEvalConfig",
    "BudgetConfig",
    "RuntimeConfig",
    "PathsConfig",
    "ExperimentConfig",
    "register_configs",
    "validate_config",
]

#: the evaluation conditions of seed 000's experiment (Table 1: retrieval, Table 2: novel initial poses)
CONDITIONS = ("retrieval", "novel_initial", "novel_goal")

#: where demonstrations come from (``dataset.source``)
DATASET_SOURCES = ("demonstrator", "lerobot", "none")


@dataclass
class EnvConfig:
    """The simulated task the policies are rolled out in (Gymnasium id + env options).

    :ivar task: task name of :func:`lfd_torch.sim.record_demonstrations` (``"pcb_insertion"``).
    :ivar env_id: registered Gymnasium id.
    :ivar robot: ``"panda"`` (torque-controlled Panda, Cartesian impedance) or ``"floating"``.
    :ivar policy_rate: command rate [Hz]: one ``Policy.act`` per env step (physics at 1 kHz).
    :ivar max_episode_time: simulated time limit of an episode [s] (failure reason ``timeout``).
    :ivar force_limit: excessive-force threshold [N] (episode aborts, ``excessive_force``).
    :ivar abort_on_collision: end the episode at the first unexpected collision (else it is logged
        and the episode counts as failed).
    :ivar settle_time: after the policy reports ``done``, keep its last command this long [s] and judge
        success then (the part may still be sliding onto the pins).
    :ivar task_kwargs: env constructor arguments (e.g. ``{"clearance": 0.0005}``).
    """

    task: str = "pcb_insertion"
    env_id: str = "lfd_torch/PCBInsertion-v0"
    robot: str = "panda"
    policy_rate: float = 100.0
    max_episode_time: float = 30.0
    force_limit: float = 60.0
    abort_on_collision: bool = False
    settle_time: float = 0.5
    task_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("policy_rate", "max_episode_time", "force_limit"):
            require_positive(f"env.{name}", getattr(self, name))
        require_non_negative("env.settle_time", self.settle_time)


@dataclass
class DatasetConfig:
    """Where the demonstrations come from.

    :ivar source: ``"demonstrator"`` (record with the scripted teacher in sim), ``"lerobot"`` (read
        an existing LeRobot v3.0 dataset from ``path``) or ``"none"`` (no demonstrations, e.g. RL).
    :ivar n_demos: demonstrations per set (seed 000: 9).
    :ivar fps: recording rate [Hz].
    :ivar seed_stride: demonstration set of run seed ``s`` uses demonstrator seeds
        ``s * seed_stride + i`` (disjoint sets for different seeds).
    :ivar randomize_goal: record the demonstrations with the case moved at each reset.
    :ivar hold_after_success: record the teacher's final press and hold after the part is seated
        (:func:`lfd_torch.sim.record_demonstrations`); False ends each demonstration at the first
        seated step, before the press loads the seat.
    :ivar path: dataset directory for ``source="lerobot"``.
    :ivar repo_id: LeRobot repo id written into the exported dataset.
    :ivar require_success: drop failed demonstrations before fitting.
    """

    source: str = "demonstrator"
    n_demos: int = 9
    fps: float = 100.0
    seed_stride: int = 1000
    randomize_goal: bool = False
    hold_after_success: bool = False
    path: str | None = None
    repo_id: str = "local/pcb_insertion"
    require_success: bool = True

    def __post_init__(self) -> None:
        require(
            self.source in DATASET_SOURCES, "dataset.source", f"one of {list(DATASET_SOURCES)}", self.source
        )
        require(self.n_demos >= 1, "dataset.n_demos", ">= 1", self.n_demos)
        require_positive("dataset.fps", self.fps)
        require(self.seed_stride >= 1, "dataset.seed_stride", ">= 1", self.seed_stride)


@dataclass
class MethodConfig:
    """A method (:class:`~lfd_torch.eval.method.Method`): ``lfd_torch.policies.make_policy(name, **params)``.

    :ivar name: method name written into the results (``two_phase``, ``tpgmm_k8``, ``tpgmm_k13``,
        ``tpgmm_bic``).
    :ivar params: keyword arguments of the factory.
    :ivar target: optional import path (``"package.module:Class"`` or ``"package.module.Class"``) of a
        :class:`~lfd_torch.eval.method.Method` class or factory called with ``**params`` instead of
        ``make_policy`` (RL agents, methods outside the package).
    """

    name: str = MISSING
    params: dict[str, Any] = field(default_factory=dict)
    target: str | None = None


@dataclass
class PeriodicEvalConfig:
    """Evaluation episodes during training (:class:`lfd_torch.eval.method.RunContext`'s ``evaluate``).

    :ivar condition: a registered condition rolled out each time the method asks (None: none).
    :ivar params: its settings (on top of the ``eval`` fields; not ``eval.condition_params``, so the
        final evaluation and the one during training can differ in size).
    :ivar every: training episodes between two evaluations (the method calls ``evaluate`` then).
    """

    condition: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    every: int = 10

    def __post_init__(self) -> None:
        require(self.every >= 1, "eval.periodic.every", ">= 1", self.every)
        if self.condition is not None:
            from lfd_torch.eval.conditions import registered_conditions

            known = list(registered_conditions())
            require(
                self.condition in known, "eval.periodic.condition", f"one of {known} or null", self.condition
            )


@dataclass
class EvalConfig:
    """Conditions and their episode distributions (documented in ``lfd_torch.eval.conditions``).

    :ivar conditions: which of :data:`CONDITIONS` to roll out, in order.
    :ivar n_retrieval: retrieval episodes (the first ``n`` demonstrations' frames; None: all).
    :ivar n_novel_initial: novel initial poses (seed 000 used 4; >= 50 for the full experiment).
    :ivar n_novel_goal: novel goal poses.
    :ivar goal_offset_xy: novel goals move the case uniformly in +-this [m] in x and y.
    :ivar goal_yaw_deg: ... and rotate it uniformly in +-this [deg] about z.
    :ivar novel_seed: base seed of the novel poses (independent of the demonstrations' seeds; the
        same poses for every method of a run seed).
    :ivar progress: tqdm progress bars over episodes.
    :ivar plots: write the plots into the run directory.
    :ivar plot_episodes: how many generated trajectories per condition the plots draw.
    :ivar condition_params: per condition name, settings passed to its builder on top of the fields
        above (conditions registered by other tasks, :func:`lfd_torch.eval.conditions.register_condition`).
    :ivar periodic: evaluation episodes during training (:class:`PeriodicEvalConfig`).
    """

    conditions: list[str] = field(default_factory=lambda: list(CONDITIONS))
    n_retrieval: int | None = None
    n_novel_initial: int = 50
    n_novel_goal: int = 50
    goal_offset_xy: float = 0.02
    goal_yaw_deg: float = 15.0
    novel_seed: int = 100_000
    progress: bool = True
    plots: bool = True
    plot_episodes: int = 9
    condition_params: dict[str, Any] = field(default_factory=dict)
    periodic: PeriodicEvalConfig = field(default_factory=PeriodicEvalConfig)

    def __post_init__(self) -> None:
        from lfd_torch.eval.conditions import registered_conditions

        known = list(registered_conditions())
        conds = list(self.conditions)
        if not conds:
            raise ValueError(f"eval.conditions must name at least one of {known}, got []")
        unknown = [c for c in conds if c not in known]
        if unknown:
            raise ValueError(f"eval.conditions has unknown condition(s) {unknown}; known: {known}")
        twice = sorted({c for c in conds if conds.count(c) > 1})
        if twice:
            raise ValueError(f"eval.conditions lists {twice} twice")
        if self.n_retrieval is not None:
            require(
                self.n_retrieval >= 1,
                "eval.n_retrieval",
                ">= 1 (or null: every demonstration)",
                self.n_retrieval,
            )
        for cond, name in (("novel_initial", "n_novel_initial"), ("novel_goal", "n_novel_goal")):
            n = getattr(self, name)
            if cond in conds:
                require(n >= 1, f"eval.{name}", f">= 1 while eval.conditions lists {cond}", n)
            else:
                require(n >= 0, f"eval.{name}", ">= 0", n)
        require_non_negative("eval.goal_offset_xy", self.goal_offset_xy)
        require_non_negative("eval.goal_yaw_deg", self.goal_yaw_deg)
        require(self.novel_seed >= 0, "eval.novel_seed", ">= 0", self.novel_seed)
        require(self.plot_episodes >= 0, "eval.plot_episodes", ">= 0", self.plot_episodes)


@dataclass
class BudgetConfig:
    """The learning stage's budget (:class:`lfd_torch.eval.method.Budget`); None = unlimited (LfD
    policies only fit and ignore it)."""

    episodes: int | None = None
    env_steps: int | None = None
    wall_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("episodes", "env_steps", "wall_s"):
            value = getattr(self, name)
            if value is not None:
                require_non_negative(f"budget.{name}", value)


@dataclass
class RuntimeConfig:
    """Per-job process settings, applied inside every job (also in reused joblib workers).

    :ivar torch_threads: ``torch.set_num_threads`` (1 per job when jobs run in parallel).
    :ivar deterministic: ``torch.use_deterministic_algorithms``.
    :ivar resume: skip a run whose ``results.json`` is complete for the same config, and skip the
        episodes an interrupted run already recorded.
    """

    torch_threads: int = 1
    deterministic: bool = False
    resume: bool = True

    def __post_init__(self) -> None:
        require(self.torch_threads >= 1, "runtime.torch_threads", ">= 1", self.torch_threads)


@dataclass
class PathsConfig:
    """Output locations (``output_root`` relative to the working directory unless absolute)."""

    output_root: str = "outputs"


@dataclass
class ExperimentConfig:
    """The root config of ``experiments/run.py``.

    :ivar name: experiment name (the sweep directory is ``<output_root>/<name>/multirun``).
    :ivar seed: run seed: selects the demonstration set and seeds torch / numpy in the job.
    """

    name: str = "default"
    seed: int = 0
    env: EnvConfig = field(default_factory=EnvConfig)
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    method: MethodConfig = field(default_factory=MethodConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)
    paths: PathsConfig = field(default_factory=PathsConfig)
    tags: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        # numpy's seeding (and the demonstrator seeds seed * seed_stride + i) needs seed >= 0
        require(self.seed >= 0, "seed", ">= 0", self.seed)


def register_configs() -> None:
    """Store the schema as ``experiment_schema`` and each method's policy config dataclass
    (``lfd_torch.policies.POLICY_CONFIGS``) as ``method/params/<name>`` (idempotent; called on import of
    ``lfd_torch.eval``). ``method/<name>.yaml`` puts the latter into ``method.params``, so a policy
    option's typo or wrong type is a composition error too, and ``results.json`` records every policy
    hyper-parameter."""
    cs = ConfigStore.instance()
    cs.store(name="experiment_schema", node=ExperimentConfig)
    from lfd_torch.policies.config import POLICY_CONFIGS

    for name, node in POLICY_CONFIGS.items():
        cs.store(group="method/params", name=name, node=node)


def validate_config(cfg: Any) -> ExperimentConfig:
    """Check a composed config against :class:`ExperimentConfig`: keys and types (also keys added with
    ``+key=``, which Hydra appends without the schema) and values (each dataclass's ``__post_init__``;
    ``method.params`` of a registered method through its policy config dataclass). Returns the config
    as the dataclass.

    :raises ValueError: a value out of range, the message starting with the full key
        (``method.params.band.beta must be > 0 ...``); omegaconf's ``ValidationError`` /
        ``ConfigKeyError`` for a wrong type or an unknown key, naming it.
    """
    from omegaconf import OmegaConf

    data = OmegaConf.to_container(cfg, resolve=True)
    if isinstance(data, dict):
        data.pop("hydra", None)
    merged = OmegaConf.merge(OmegaConf.structured(ExperimentConfig), data)
    out: ExperimentConfig = OmegaConf.to_object(merged)  # type: ignore[assignment]
    from lfd_torch.policies import POLICY_CONFIGS
    from lfd_torch.policies.config import build_config

    if out.method.target is None and out.method.name in POLICY_CONFIGS:
        try:
            build_config(POLICY_CONFIGS[out.method.name], out.method.params)
        except ValueError as err:
            raise ValueError(f"method.params.{err}") from err
    return out
