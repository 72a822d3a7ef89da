"""One episode of any :class:`~lfd_torch.eval.method.Method` in a simulated task, measured.

The loop (one ``Method.act`` per env step at the env's ``policy_rate``; physics and the 1 kHz
Cartesian impedance controller run inside the env step)::

    obs, info = env.reset(seed=spec.seed, options=spec.reset_options())
    method.reset(EpisodeContext(env, Observation(obs, info, 0, 0.0), spec.condition, spec.episode,
                                seed, reset_options=options, stage=stage))
    repeat: stop if method.stop_reason
            action = method.act(Observation(obs, info, step, step * env.dt))
            stop if method.stop_reason; once method.done, hold the action for ``settle_time``, then stop
            obs, reward, terminated, truncated, info = env.step(action); method.observe(Transition(...))
    record = EpisodeRecord(...); method.end_episode(record)

The runner knows nothing method-specific: the LfD policies plan inside ``reset`` and turn their
impedance commands into the env's pose action themselves (:mod:`lfd_torch.policies.adapters`). What it
measures comes from the task env (an :class:`~lfd_torch.sim.tasks.base.AssemblyEnv`): the EE path from
the robot driver (whatever the observation mode), success / failure / peak force / time from ``info``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfd_torch.eval.conditions import EpisodeSpec
from lfd_torch.eval.method import EpisodeContext, Method, Observation, Transition
from lfd_torch.eval.results import EpisodeRecord

__all__ = ["EpisodeTrace", "run_episode"]


@dataclass
class EpisodeTrace:
    """What the plots need from an episode.

    :ivar spec: the episode. :ivar executed: (T, 3) measured EE positions (every ``keep_every``-th).
    :ivar record: the episode's record. :ivar data: the method's :meth:`~Method.episode_trace` (e.g.
        ``"generated"``: the LfD plan's (T, 3) positions).
    """

    spec: EpisodeSpec
    executed: np.ndarray
    record: EpisodeRecord
    data: dict[str, Any] = field(default_factory=dict)


def _ee_position(env: Any) -> np.ndarray | None:
    """The measured EE position (3,) of a task env (its robot driver), None for other envs."""
    driver = getattr(env, "driver", None)
    return None if driver is None else np.asarray(driver.ee_pose()[0], float)


def _numbers(d: dict[str, Any]) -> dict[str, float]:
    return {k: float(v) for k, v in d.items() if isinstance(v, (int, float, bool)) and np.isfinite(float(v))}


def run_episode(
    env: Any,
    method: Method,
    spec: EpisodeSpec,
    *,
    seed: int,
    name: str | None = None,
    stage: str = "eval",
    settle_time: float = 0.5,
    keep_every: int = 5,
    on_step: Callable[[Any], None] | None = None,
) -> EpisodeTrace:
    """Roll out one episode of ``method`` and measure it (see the module docstring).

    :param env: the unwrapped task env, built with the method's
        :meth:`~lfd_torch.eval.method.Method.env_requirements`.
    :param method: a method ready to act (learned / fitted).
    :param spec: the episode (condition, index, reset seed and options).
    :param seed: run seed written into the record. :param name: method name for the record
        (default ``method.name``). :param stage: ``"eval"`` or ``"train"``.
    :param settle_time: after ``method.done``, hold its last action this long [s] before judging.
    :param keep_every: keep every n-th measured position in the trace (plots).
    :param on_step: called with the env after every ``env.step`` (e.g. to record task state such as
        ``env.part_in_fixture()``); it must not change the env.
    :returns: the trace, with the :class:`~lfd_torch.eval.results.EpisodeRecord` in ``.record``.
    """
    t_wall = time.perf_counter()
    options = spec.reset_options()
    obs, info = env.reset(seed=int(spec.seed), options=options)
    dt = float(env.dt)
    observation = Observation(obs, info, 0, 0.0)
    extras: dict[str, Any] = dict(spec.description)
    initial = getattr(env, "initial_pose", None)
    if initial is not None:
        extras["initial_position"] = [float(x) for x in initial[0]]
        extras["initial_quaternion"] = [float(x) for x in initial[1]]
    extras["ik_converged"] = bool(info.get("ik_converged", True))
    t0 = time.perf_counter()
    method.reset(
        EpisodeContext(env, observation, spec.condition, int(spec.episode), int(seed), options, stage)
    )
    reset_s = time.perf_counter() - t0
    settle_steps = int(round(settle_time / dt))
    p = _ee_position(env)
    pos_prev = None if p is None else p.copy()
    executed = [] if p is None else [p.copy()]
    path = 0.0 if p is not None else float("nan")
    stop_reason: str | None = None
    done_at: int | None = None
    act_s = 0.0
    diag_max: dict[str, float] = {}
    diag_last: dict[str, float] = {}
    step = 0
    ret = 0.0
    action: np.ndarray | None = None
    while True:
        if done_at is None:
            if method.stop_reason:
                stop_reason = str(method.stop_reason)
                break
            t1 = time.perf_counter()
            action = np.asarray(method.act(observation))
            act_s += time.perf_counter() - t1
            for k, v in _numbers(method.diagnostics()).items():
                diag_max[k] = max(v, diag_max.get(k, float("-inf")))
                diag_last[k] = v
            if method.stop_reason:
                stop_reason = str(method.stop_reason)
                break
            if method.done:
                done_at = step
        elif step - done_at >= settle_steps:
            break
        assert action is not None
        obs, reward, terminated, truncated, info = env.step(action)
        step += 1
        ret += float(reward)
        nxt = Observation(obs, info, step, step * dt)
        method.observe(Transition(observation, action, float(reward), nxt, bool(terminated), bool(truncated)))
        observation = nxt
        if on_step is not None:
            on_step(env)
        p = _ee_position(env)
        if p is not None and pos_prev is not None:
            path += float(np.linalg.norm(p - pos_prev))
            pos_prev = p.copy()
            if step % keep_every == 0:
                executed.append(p.copy())
        if terminated or truncated:
            break
    if pos_prev is not None:
        executed.append(pos_prev.copy())
    env_failure = str(info.get("failure_reason", "none"))
    collided = bool(info.get("collided", False))
    seated = bool(info.get("success", False))
    if stop_reason is not None:
        failure = stop_reason
    elif env_failure != "none":
        failure = env_failure
    elif collided:
        failure = "unexpected_collision"
    elif not seated:
        failure = "not_seated"
    else:
        failure = "none"
    fc = info.get("first_collision")
    extras.update(
        {
            "seated": seated,
            "collided": collided,
            "first_collision": None if fc is None else f"{fc['geom1']} / {fc['geom2']} at {fc['time']:.3f} s",
            "failure_detail": info.get("failure_detail", ""),
            "insertion_depth": float(info.get("insertion_depth", float("nan"))),
            "max_moment": float(info.get("max_moment", float("nan"))),
            "method_done": done_at is not None,
            "reset_time_s": reset_s,
            "act_time_s": act_s,
            "wall_time_s": time.perf_counter() - t_wall,
            "diagnostics_max": diag_max,  # Method.diagnostics() (e.g. band_ratio), max over the episode
            "diagnostics_last": diag_last,
            "stop_step": step if stop_reason is not None else None,
        }
    )
    extras.update(method.episode_extras())
    rec = EpisodeRecord(
        method=str(name or method.name),
        condition=spec.condition,
        seed=int(seed),
        episode=int(spec.episode),
        success=failure == "none",
        failure_reason=failure,
        executed_path_length=path,
        duration_s=float(info.get("time", step * dt)),
        peak_force=float(info.get("max_force", float("nan"))),
        stage=stage,
        episode_return=ret,
        n_steps=step,
        metrics=_numbers_or_nan(method.episode_metrics()),
        extras=extras,
    )
    trace = EpisodeTrace(spec, np.asarray(executed).reshape(-1, 3), rec, dict(method.episode_trace()))
    method.end_episode(rec)
    return trace


def _numbers_or_nan(d: dict[str, Any]) -> dict[str, float]:
    """Metrics as floats (NaN kept: a metric that does not exist for this episode, e.g. no plan)."""
    out = {}
    for k, v in d.items():
        if not isinstance(v, (int, float, bool, np.number)):
            raise TypeError(f"Method.episode_metrics()[{k!r}] must be a number, got {type(v).__name__}")
        out[str(k)] = float(v)
    return out
