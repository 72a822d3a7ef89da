"""Roll a :class:`~lfd_torch.policies.Policy` out in a simulated task, one episode at a time.

The loop (one ``Policy.act`` per env step at ``policy_rate``, physics and the 1 kHz Cartesian
impedance controller inside the env step)::

    obs = env.reset(seed, options={"goal": (case pos, yaw), "initial_pose": (p0, q0)})
    plan = policy.plan(EpisodeFrames(initial=measured start pose, goal=env goal pose))
    policy.reset(plan)
    repeat: cmd = policy.act(Observation(t, p, q, wrench))
            stop if cmd.stop_reason; settle for ``settle_time`` then stop if cmd.done
            env.step([cmd.position, cmd.quaternion, cmd.wrench_ff, gain phase])

Gains: the env's ``"pose"`` action carries an impedance *phase* in [0, 1] that moves ``k_pos``
linearly from seed 000's approaching (6000 N/m) to its assembling (3000 N/m) stiffness and derives
the other gains by the seed 000 rule (``k_ori = sqrt(k_pos)``, ``d_pos = 100``, ``d_ori = 10``; one
rule, :mod:`lfd_torch.impedance`), so ``Command.k_pos`` maps to ``phase = (6000 - k_pos) / 3000`` and
the controller runs with ``seed000_gains(k_pos)`` at every stiffness in [3000, 6000] N/m. Explicit
``Command.gains`` are checked against those; a ``k_pos`` outside [3000, 6000] or gains the env
cannot apply raise ``ValueError`` rather than being silently changed.

The observation's wrench is the env's ``wrench_mean`` (mean over the last step's physics steps, the
anti-aliased reading the demonstrations were recorded with).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from lfd_torch.data import Pose
from lfd_torch.eval.conditions import EpisodeSpec
from lfd_torch.eval.results import EpisodeRecord
from lfd_torch.impedance import K_APPROACHING, K_ASSEMBLING, phase_gains, stiffness_phase
from lfd_torch.policies.base import Command, EpisodeFrames, Observation, Plan, Policy

__all__ = ["EpisodeTrace", "run_episode", "command_to_action", "K_APPROACH", "K_ASSEMBLE"]

#: seed 000 sec. 3.2 stiffness of the approaching / assembling phase [N/m] (the env's phase 0 / 1)
K_APPROACH, K_ASSEMBLE = K_APPROACHING, K_ASSEMBLING


@dataclass
class EpisodeTrace:
    """What the plots need from an episode: the plan and the measured EE path."""

    spec: EpisodeSpec
    plan: Plan | None
    executed: np.ndarray  # (T, 3)
    record: EpisodeRecord
    extras: dict[str, Any] = field(default_factory=dict)


def _np(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().double().numpy()
    return np.asarray(x, dtype=np.float64)


def command_to_action(cmd: Command, rtol: float = 1e-9) -> np.ndarray:
    """The env's 14-d ``"pose"`` action ``[p (3), q (4), w_ff (6), gain phase (1)]`` for a command.

    The phase is :func:`lfd_torch.impedance.stiffness_phase` of ``cmd.k_pos``; the env then applies
    :func:`lfd_torch.impedance.phase_gains` of it, i.e. ``seed000_gains(k_pos)`` exactly.

    :param rtol: explicit ``cmd.gains`` must match those gains within this relative tolerance.
    :raises ValueError: ``k_pos`` outside [3000, 6000] N/m, or ``gains`` the env cannot apply (e.g. a
        ``d_pos`` other than 100 N s/m, or ``k_ori`` off the ``sqrt(k_pos)`` rule).
    """
    k = float(cmd.k_pos)
    phase = stiffness_phase(k)
    if cmd.gains is not None:
        env_g = phase_gains(phase)
        for name, v in cmd.gains.items():
            ref = env_g.get(name)
            if ref is None or abs(float(v) - ref) > rtol * max(abs(ref), 1.0):
                raise ValueError(
                    f"Command.gains[{name!r}] = {v} cannot be applied: the env's pose action sets "
                    f"{ref} at k_pos = {k} (k_pos linear in the impedance phase, the other gains by the "
                    "seed 000 rule, lfd_torch.impedance)"
                )
    q = _np(cmd.quaternion)
    q = q / max(float(np.linalg.norm(q)), 1e-12)
    w = np.zeros(6) if cmd.wrench_ff is None else _np(cmd.wrench_ff)
    return np.concatenate([_np(cmd.position), q, w, [phase]])


def _observation(obs: np.ndarray, info: dict[str, Any], t: float) -> Observation:
    w = info.get("wrench_mean", info.get("wrench", np.zeros(6)))
    return Observation(
        time=float(t),
        ee_position=torch.as_tensor(obs[:3].copy(), dtype=torch.float64),
        ee_quaternion=torch.as_tensor(obs[3:7].copy(), dtype=torch.float64),
        wrench=torch.as_tensor(np.asarray(w, float).copy(), dtype=torch.float64),
    )


def run_episode(
    env: Any,
    policy: Policy,
    spec: EpisodeSpec,
    *,
    method: str,
    seed: int,
    settle_time: float = 0.5,
    keep_every: int = 5,
    on_step: Callable[[Any], None] | None = None,
) -> EpisodeTrace:
    """Roll out one episode and measure it (see the module docstring).

    :param env: the unwrapped task env (an :class:`~lfd_torch.sim.tasks.AssemblyEnv`, ``"pose"`` actions).
    :param policy: a fitted policy.
    :param spec: the episode (case pose, start pose, reset seed).
    :param method: method name written into the record; :param seed: run seed written into it.
    :param settle_time: after ``cmd.done``, hold the last command this long [s] before judging success.
    :param keep_every: keep every n-th measured position in the trace (plots).
    :param on_step: called with the env after every ``env.step`` (e.g. to record task state such as
        ``env.part_in_fixture()``); it must not change the env.
    :returns: the trace, with the :class:`~lfd_torch.eval.results.EpisodeRecord` in ``.record``.
    """
    t_wall = time.perf_counter()
    obs, info = env.reset(seed=int(spec.start_seed), options=spec.reset_options())
    p0, q0 = env.initial_pose
    frames = EpisodeFrames(
        initial=Pose(torch.as_tensor(p0, dtype=torch.float64), torch.as_tensor(q0, dtype=torch.float64)),
        goal=Pose(
            torch.as_tensor(env.goal_pos, dtype=torch.float64),
            torch.as_tensor(env.goal_quat, dtype=torch.float64),
        ),
    )
    extras: dict[str, Any] = {
        "initial_position": [float(x) for x in p0],
        "initial_quaternion": [float(x) for x in q0],
        "fixture_position": list(spec.fixture_pos),
        "fixture_yaw": float(spec.fixture_yaw),
        "ik_converged": bool(info.get("ik_converged", True)),
    }
    t0 = time.perf_counter()
    try:
        plan = policy.plan(frames)
    except Exception as err:  # a method that cannot plan for these frames fails the episode
        rec = EpisodeRecord(
            method,
            spec.condition,
            seed,
            spec.episode,
            False,
            "plan_error",
            float("nan"),
            0.0,
            0.0,
            0.0,
            {**extras, "error": f"{type(err).__name__}: {err}"},
        )
        return EpisodeTrace(spec, None, np.asarray(p0, float)[None], rec, {})
    plan_s = time.perf_counter() - t0
    policy.reset(plan)
    dt = float(env.dt)
    settle_steps = int(round(settle_time / dt))
    pos_prev = np.asarray(obs[:3], float).copy()
    executed = [pos_prev.copy()]
    path = 0.0
    stop_reason: str | None = None
    done_at: int | None = None
    policy_s = 0.0
    info_max: dict[str, float] = {}
    info_last: dict[str, float] = {}
    step = 0
    action = None
    terminated = truncated = False
    while True:
        if done_at is None:
            t1 = time.perf_counter()
            cmd = policy.act(_observation(obs, info, step * dt))
            policy_s += time.perf_counter() - t1
            for name, v in (getattr(cmd, "info", None) or {}).items():
                if isinstance(v, (int, float, bool)) and np.isfinite(float(v)):
                    info_max[name] = max(float(v), info_max.get(name, float("-inf")))
                    info_last[name] = float(v)
            if cmd.stop_reason:
                stop_reason = str(cmd.stop_reason)
                break
            action = command_to_action(cmd)
            if cmd.done:
                done_at = step
        elif step - done_at >= settle_steps:
            break
        assert action is not None
        obs, _, terminated, truncated, info = env.step(action)
        step += 1
        if on_step is not None:
            on_step(env)
        p = np.asarray(obs[:3], float)
        path += float(np.linalg.norm(p - pos_prev))
        pos_prev = p.copy()
        if step % keep_every == 0:
            executed.append(p.copy())
        if terminated or truncated:
            break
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
    success = failure == "none"
    fc = info.get("first_collision")
    extras.update(
        {
            "seated": seated,
            "collided": collided,
            "first_collision": None if fc is None else f"{fc['geom1']} / {fc['geom2']} at {fc['time']:.3f} s",
            "failure_detail": info.get("failure_detail", ""),
            "insertion_depth": float(info.get("insertion_depth", float("nan"))),
            "max_moment": float(info.get("max_moment", float("nan"))),
            "n_steps": step,
            "plan_done": done_at is not None,
            "plan_points": int(plan.positions.shape[0]),
            "plan_time_s": plan_s,
            "policy_time_s": policy_s,
            "wall_time_s": time.perf_counter() - t_wall,
            "policy_info_max": info_max,  # Command.info diagnostics (e.g. band_ratio), max over the episode
            "policy_info_last": info_last,
            "stop_step": step if stop_reason is not None else None,
        }
    )
    rec = EpisodeRecord(
        method=method,
        condition=spec.condition,
        seed=int(seed),
        episode=int(spec.episode),
        success=success,
        failure_reason=failure,
        generated_path_length=float(plan.path_length),
        executed_path_length=path,
        duration_s=float(info.get("time", step * dt)),
        peak_force=float(info.get("max_force", float("nan"))),
        extras=extras,
    )
    return EpisodeTrace(spec, plan, np.asarray(executed), rec, {})
