"""The options common to every task env: :class:`TaskConfig` (a frozen value) and its defaults."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

__all__ = ["TaskConfig", "TASK_CONFIG_DEFAULTS"]


#: Common defaults of the :class:`TaskConfig` fields: a field left ``None`` takes the task's own default
#: (:attr:`AssemblyEnv.config_defaults`), else this value.
TASK_CONFIG_DEFAULTS: Mapping[str, Any] = MappingProxyType(
    {
        "robot": "panda",
        "policy_rate": 10.0,
        "controller_rate": 1000.0,
        "max_episode_time": 20.0,
        "force_limit": 70.0,
        "torque_limit": 4.0,
        "abort_on_collision": False,
        "max_velocity": 50.0,
        "action_mode": "pose",
        "observation_mode": "default",
        "randomize_goal": False,
        "max_collision_events": 32,
        "terminate_on_success": True,
        "force_filter_time": 0.01,
        "success_check_every": 10,
        "extra": MappingProxyType({}),
    }
)


@dataclass(frozen=True)
class TaskConfig:
    """Options common to all task envs: a value (frozen; :meth:`replace` makes a changed copy).

    Every field defaults to ``None``, which means "the task's default": an env fills it from its own
    :attr:`~AssemblyEnv.config_defaults` (e.g. the peg env's ``"force"`` actions at 2 Hz), then from
    :data:`TASK_CONFIG_DEFAULTS`. So ``PegInHoleEnv(config=TaskConfig(policy_rate=5.0))`` changes the
    rate only, and keyword overrides (``PegInHoleEnv(config=cfg, policy_rate=5.0)``) build a new config
    and leave ``cfg`` as it was. ``env.cfg`` is the complete (resolved) config of an env.

    :param robot: ``"panda"`` (torque-controlled Panda, default) or ``"floating"`` (robot-free
        carrier; Cartesian actions only, zeros for joint readings).
    :param policy_rate: env steps per second [Hz].
    :param controller_rate: torque-controller updates per second [Hz] (<= 1000, divides 1000).
    :param max_episode_time: episode time limit [s] (truncation).
    :param force_limit: excessive-force threshold on ``|f|`` [N]; :param torque_limit: on ``|m|`` [Nm].
    :param abort_on_collision: terminate at the first unexpected collision.
    :param max_velocity: any ``|qvel|`` above this [m/s or rad/s] counts as a physics blow-up.
    :param action_mode: task-specific (see each env); :param observation_mode: task-specific.
    :param randomize_goal: sample the fixture (goal) pose at each reset.
    :param max_collision_events: how many collision events ``info["collisions"]`` keeps (an event is
        logged when a geom pair starts touching, not at every step of a sustained contact).
    :param terminate_on_success: end the episode (``terminated``) when the goal is reached; False
        keeps it running (``info["success"]`` then tells whether the goal holds at each step) --
        used by the demonstrators to record the final press / hold.
    :param force_filter_time: time constant [s] of the first-order low-pass on the wrench used for the
        excessive-force check (a real F/T chain filters too; impacts of stiff contacts last ~1 ms).
        0 checks the raw per-step wrench. ``max_force`` / ``max_moment`` report the filtered values.
    :param success_check_every: physics steps between success checks inside an env step (the episode
        ends as soon as the goal is reached, not only at the end of the env step).
    :param extra: free-form task options (read-only mapping once resolved).
    """

    robot: str | None = None
    policy_rate: float | None = None
    controller_rate: float | None = None
    max_episode_time: float | None = None
    force_limit: float | None = None
    torque_limit: float | None = None
    abort_on_collision: bool | None = None
    max_velocity: float | None = None
    action_mode: str | None = None
    observation_mode: str | None = None
    randomize_goal: bool | None = None
    max_collision_events: int | None = None
    terminate_on_success: bool | None = None
    force_filter_time: float | None = None
    success_check_every: int | None = None
    extra: Mapping[str, Any] | None = None

    def replace(self, **changes: Any) -> TaskConfig:
        """A copy with ``changes`` applied (``None`` = back to the task's default).

        :raises TypeError: for a name that is not a field (the message names it).
        """
        unknown = sorted(set(changes) - _TASK_CONFIG_FIELDS)
        if unknown:
            raise TypeError(
                f"unknown TaskConfig option(s) {unknown}; the fields are {sorted(_TASK_CONFIG_FIELDS)}"
            )
        return dataclasses.replace(self, **changes)

    def resolved(self, task_defaults: Mapping[str, Any] | None = None) -> TaskConfig:
        """The complete config: this config's fields, then ``task_defaults``, then
        :data:`TASK_CONFIG_DEFAULTS` for the fields still ``None``."""
        task = dict(task_defaults or {})
        unknown = sorted(set(task) - _TASK_CONFIG_FIELDS)
        if unknown:
            raise TypeError(f"unknown TaskConfig option(s) {unknown} in the task defaults")
        values: dict[str, Any] = {}
        for name in _TASK_CONFIG_FIELDS:
            v = getattr(self, name)
            if v is None:
                v = task.get(name, TASK_CONFIG_DEFAULTS[name])
            values[name] = v
        values["extra"] = MappingProxyType(dict(values["extra"]))
        return TaskConfig(**values)


_TASK_CONFIG_FIELDS = frozenset(f.name for f in dataclasses.fields(TaskConfig))
assert _TASK_CONFIG_FIELDS == set(TASK_CONFIG_DEFAULTS), "TASK_CONFIG_DEFAULTS must cover every field"
