"""Synthetic two-phase peg-in-hole demonstrations (no simulator): for tests, benchmarks and the CLI.

The trajectories are smooth and plausible, not physical: a minimum-jerk approach from a random start
pose to a point above the hole, then a slow insertion along -z with a contact wrench. Every field of
:class:`~lfd_torch.data.Demonstration` is filled, so round trips exercise the whole container.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from lfd_torch.data.demonstration import Demonstration, DemonstrationSet, Pose
from lfd_torch.geometry.quaternion import axis_angle_to_quat, quat_make_continuous, quat_mul, quat_slerp

__all__ = ["synthetic_demonstration", "synthetic_set"]

PHASE_NAMES = ("approaching", "assembling")


def _min_jerk(s: Tensor) -> Tensor:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def synthetic_demonstration(
    num_steps: int = 200,
    fps: float = 100.0,
    *,
    generator: torch.Generator | None = None,
    task: str = "insert the peg into the hole",
    joints: int = 7,
    dtype: torch.dtype = torch.float32,
) -> Demonstration:
    """One synthetic episode with every field set.

    :param num_steps: ``T`` (>= 4); the switch happens at 60 % of the episode.
    :param fps: rate; ``timestamps = arange(T) / fps`` (computed in float64, then cast).
    :param generator: torch random generator (seeded for reproducibility).
    :param joints: ``J`` joint count.
    :param dtype: float dtype of the tensors.
    """
    if num_steps < 4:
        raise ValueError(f"synthetic_demonstration: num_steps must be >= 4, got {num_steps}")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"synthetic_demonstration: fps must be a positive finite number, got {fps!r}")
    g = generator
    f64 = torch.float64
    goal_pos = torch.tensor([0.5, 0.0, 0.1], dtype=f64) + 0.02 * torch.randn(3, generator=g, dtype=f64)
    goal_q = torch.tensor([0.0, 1.0, 0.0, 0.0], dtype=f64)  # tool pointing down
    start_pos = (
        goal_pos + torch.tensor([0.0, 0.0, 0.25], dtype=f64) + 0.08 * torch.randn(3, generator=g, dtype=f64)
    )
    tilt = axis_angle_to_quat(
        torch.randn(3, generator=g, dtype=f64), 0.3 * torch.rand((), generator=g, dtype=f64)
    )
    start_q = quat_mul(tilt, goal_q)
    above = goal_pos + torch.tensor([0.0, 0.0, 0.03], dtype=f64)

    n_switch = max(2, int(round(0.6 * num_steps)))
    s1 = _min_jerk(torch.linspace(0, 1, n_switch, dtype=f64))
    s2 = _min_jerk(torch.linspace(0, 1, num_steps - n_switch + 1, dtype=f64))[1:]
    pos = torch.cat([start_pos + s1[:, None] * (above - start_pos), above + s2[:, None] * (goal_pos - above)])
    quat = torch.cat(
        [quat_slerp(start_q.expand(n_switch, 4), goal_q.expand(n_switch, 4), s1), goal_q.expand(len(s2), 4)]
    )
    quat = quat_make_continuous(quat / quat.norm(dim=-1, keepdim=True))

    t = torch.arange(num_steps, dtype=f64) / fps
    phase = torch.cat(
        [torch.zeros(n_switch, dtype=torch.long), torch.ones(num_steps - n_switch, dtype=torch.long)]
    )
    contact = phase.to(f64) * (
        1 - torch.exp(-torch.arange(num_steps, dtype=f64).sub(n_switch).clamp(min=0) / 5)
    )
    wrench = torch.zeros(num_steps, 6, dtype=f64)
    wrench[:, 2] = 8.0 * contact + 0.2 * torch.randn(num_steps, generator=g, dtype=f64) * contact
    wrench[:, :2] = 0.5 * torch.randn(num_steps, 2, generator=g, dtype=f64) * contact[:, None]
    wrench[:, 3:] = 0.05 * torch.randn(num_steps, 3, generator=g, dtype=f64) * contact[:, None]

    phase_q = torch.linspace(0, 1, joints, dtype=f64)
    q_joints = 0.3 * torch.sin(2 * math.pi * (t[:, None] / t[-1].clamp(min=1e-9) * 0.5 + phase_q))
    q_joints = q_joints + torch.randn(joints, generator=g, dtype=f64) * 0.1
    qd = torch.gradient(q_joints, spacing=(t,), dim=0)[0]
    tau = 2.0 * q_joints + 0.1 * qd
    action = torch.cat([pos, quat], dim=-1)
    reward = -(pos - goal_pos).norm(dim=-1)
    done = torch.zeros(num_steps, dtype=torch.bool)
    done[-1] = True
    success = bool((pos[-1] - goal_pos).norm() < 1e-3)

    def c(x: Tensor) -> Tensor:
        return x.to(dtype).contiguous()

    return Demonstration(
        timestamps=c(t),
        joint_positions=c(q_joints),
        joint_velocities=c(qd),
        joint_torques=c(tau),
        ee_position=c(pos),
        ee_quaternion=c(quat),
        wrench=c(wrench),
        action=c(action),
        reward=c(reward),
        done=done,
        phase=phase,
        phase_names=PHASE_NAMES,
        initial_pose=Pose(c(pos[0]), c(quat[0])),
        goal_pose=Pose(c(goal_pos), c(goal_q)),
        switch_pose=Pose(c(pos[n_switch]), c(quat[n_switch])),
        success=success,
        task=task,
    )


def synthetic_set(
    num_episodes: int = 5,
    num_steps: int | tuple[int, int] = 200,
    fps: float = 100.0,
    *,
    seed: int = 0,
    robot_type: str = "panda",
    tasks: tuple[str, ...] = ("insert the peg into the hole",),
    dtype: torch.dtype = torch.float32,
) -> DemonstrationSet:
    """A :class:`DemonstrationSet` of synthetic episodes.

    :param num_steps: a fixed ``T`` or a ``(low, high)`` range (inclusive) drawn per episode.
    :param tasks: task strings, assigned round-robin to the episodes.
    """
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"synthetic_set: fps must be a positive finite number, got {fps!r}")
    g = torch.Generator().manual_seed(seed)
    demos = []
    for i in range(num_episodes):
        if isinstance(num_steps, tuple):
            n = int(torch.randint(num_steps[0], num_steps[1] + 1, (), generator=g))
        else:
            n = num_steps
        demos.append(synthetic_demonstration(n, fps, generator=g, task=tasks[i % len(tasks)], dtype=dtype))
    return DemonstrationSet(demos, fps=fps, robot_type=robot_type)
