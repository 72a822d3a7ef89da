"""The evaluation conditions and their documented episode distributions.

An :class:`EpisodeSpec` fixes everything an episode needs before the policy sees it: the case (goal)
pose given as fixture position + yaw, and the initial end-effector pose. Specs depend only on the
run seed and the config, never on the method, so every method of a seed meets the same episodes.

* ``retrieval`` -- the demonstrations' own frames (seed 000 Table 1): episode ``i`` starts at
  demonstration ``i``'s measured initial pose with its goal.
* ``novel_initial`` -- new initial poses, goal fixed at the nominal case pose (seed 000 Table 2; the
  paper used 4). The poses are drawn from the PCB env's start distribution (the demonstrator's, so
  they are *in* distribution but not demonstrated): relative to the case, x in [-0.17, -0.07] m, y in
  [-0.13, 0.13] m, z in [0.10, 0.22] m (re-drawn within 7 cm of the camera post), yaw uniform in
  +-30 deg, tilt uniform in [0, 12] deg about a random horizontal axis; seeds
  ``novel_seed + 10_000 * run_seed + i`` (disjoint from the demonstrator's seeds).
* ``novel_goal`` -- the case moved uniformly by +-``goal_offset_xy`` (2 cm) in x and y and rotated by
  +-``goal_yaw_deg`` (15 deg) about z (the env's ``randomize_goal`` ranges), with an initial pose
  drawn as above relative to the moved case.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_torch.data import DemonstrationSet

__all__ = ["EpisodeSpec", "make_episode_specs", "fixture_from_goal"]


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to roll out.

    :ivar condition: ``retrieval`` / ``novel_initial`` / ``novel_goal``.
    :ivar episode: index within the condition.
    :ivar fixture_pos: (3,) case (fixture) position [m]; :ivar fixture_yaw: its yaw [rad].
    :ivar initial_position: (3,) start EE position, or None to let the env draw it from ``start_seed``.
    :ivar initial_quaternion: (4,) start EE orientation (w, x, y, z), or None.
    :ivar start_seed: seed of the env reset (start-pose draw and IK restarts).
    """

    condition: str
    episode: int
    fixture_pos: tuple[float, float, float]
    fixture_yaw: float
    initial_position: tuple[float, ...] | None
    initial_quaternion: tuple[float, ...] | None
    start_seed: int

    def reset_options(self) -> dict:
        """``env.reset(options=...)`` for this episode."""
        opts: dict = {"goal": (np.asarray(self.fixture_pos, float), float(self.fixture_yaw))}
        if self.initial_position is not None and self.initial_quaternion is not None:
            opts["initial_pose"] = (
                np.asarray(self.initial_position, float),
                np.asarray(self.initial_quaternion, float),
            )
        return opts


def fixture_from_goal(
    env, goal_position: np.ndarray, goal_quaternion: np.ndarray
) -> tuple[np.ndarray, float]:
    """Case pose (position, yaw) whose EE goal pose is ``(goal_position, goal_quaternion)``.

    Inverts ``AssemblyEnv.set_goal`` (goal quaternion = fixture yaw * EE_DOWN, goal position = fixture
    position + a yaw-dependent offset); leaves the env's goal as it found it.
    """
    from lfd_torch.sim.tasks.base import EE_DOWN, quat_conj, quat_mul, quat_to_mat

    qf = quat_mul(np.asarray(goal_quaternion, float), quat_conj(EE_DOWN))
    r = quat_to_mat(qf)
    yaw = float(np.arctan2(r[1, 0], r[0, 0]))
    old = (env.fixture_pos.copy(), float(np.arctan2(env.fixture_rot[1, 0], env.fixture_rot[0, 0])))
    env.set_goal(old[0], yaw)
    offset = env.goal_pos - env.fixture_pos
    env.set_goal(*old)
    return np.asarray(goal_position, float) - offset, yaw


def _nominal_fixture(env) -> tuple[np.ndarray, float]:
    """The case pose of an env built with ``randomize_goal=False`` (its reset keeps the nominal pose)."""
    if getattr(env.cfg, "randomize_goal", False):
        raise ValueError("the rollout env must have randomize_goal=False (conditions set the goal)")
    env.reset(seed=0)
    return env.fixture_pos.copy(), 0.0


def make_episode_specs(
    condition: str,
    *,
    env,
    demos: DemonstrationSet,
    run_seed: int,
    n_retrieval: int | None,
    n_novel_initial: int,
    n_novel_goal: int,
    goal_offset_xy: float,
    goal_yaw_deg: float,
    novel_seed: int,
) -> list[EpisodeSpec]:
    """The episodes of ``condition`` (see the module docstring for the distributions).

    :param env: the (unwrapped) task env, used to invert goal poses and for the nominal case pose.
    """
    if not hasattr(env, "fixture_pos"):
        env.reset(seed=0)  # the env's frames exist after a first reset
    if condition == "retrieval":
        n = len(demos) if n_retrieval is None else min(int(n_retrieval), len(demos))
        specs = []
        for i in range(n):
            d = demos[i]
            fpos, fyaw = fixture_from_goal(env, d.goal_pose.position.numpy(), d.goal_pose.quaternion.numpy())
            specs.append(
                EpisodeSpec(
                    "retrieval",
                    i,
                    tuple(float(x) for x in fpos),
                    fyaw,
                    tuple(float(x) for x in d.initial_pose.position.tolist()),
                    tuple(float(x) for x in d.initial_pose.quaternion.tolist()),
                    start_seed=novel_seed + 10_000 * run_seed + i,
                )
            )
        return specs
    base = novel_seed + 10_000 * run_seed
    if condition == "novel_initial":
        fpos, fyaw = _nominal_fixture(env)
        return [
            EpisodeSpec(
                "novel_initial",
                i,
                tuple(float(x) for x in fpos),
                fyaw,
                None,
                None,
                start_seed=base + 1000 + i,
            )
            for i in range(int(n_novel_initial))
        ]
    if condition == "novel_goal":
        rng = np.random.default_rng(base + 7)
        fpos0, _ = _nominal_fixture(env)
        specs = []
        for i in range(int(n_novel_goal)):
            off = rng.uniform(-goal_offset_xy, goal_offset_xy, size=2)
            yaw = float(np.radians(rng.uniform(-goal_yaw_deg, goal_yaw_deg)))
            fpos = fpos0 + np.array([off[0], off[1], 0.0])
            specs.append(
                EpisodeSpec(
                    "novel_goal",
                    i,
                    tuple(float(x) for x in fpos),
                    yaw,
                    None,
                    None,
                    start_seed=base + 5000 + i,
                )
            )
        return specs
    raise ValueError(f"unknown condition {condition!r}; expected one of retrieval, novel_initial, novel_goal")
