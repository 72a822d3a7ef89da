"""Evaluation conditions of the trunk tasks (registered in :mod:`lfd_torch.eval.conditions`).

* ``trunk_retrieval`` -- the demonstrations' own task frames: point to point, episode ``i`` starts
  from demonstration ``i``'s commanded start lengths (its first ``action``) with its goal pose;
  tracking, the cup follows demonstration ``i``'s recorded cup trajectory.
* ``trunk_novel`` -- ``n_episodes`` (default 50) new situations: point to point, start and goal
  postures drawn around the nominal ones with the env's ``frame_noise`` (the demonstrations' own
  distribution, not demonstrated); tracking, new cup trajectories (``cup_seed``). Seeds
  ``novel_seed + 10_000 * run_seed + i``, disjoint from the demonstrations'.
"""

from __future__ import annotations

import numpy as np

from lfd_torch.eval.conditions import ConditionRequest, EpisodeSpec, register_condition

__all__: list[str] = []


def _t(x) -> tuple:
    return tuple(float(v) for v in np.asarray(x, float).reshape(-1))


@register_condition("trunk_retrieval")
def _trunk_retrieval(req: ConditionRequest) -> list[EpisodeSpec]:
    """The demonstrations' own frames (module docstring)."""
    if req.demos is None:
        raise ValueError("trunk_retrieval needs demonstrations (the experiment has none)")
    n = req.settings.get("n_episodes") or req.settings.get("n_retrieval") or len(req.demos)
    n = min(int(n), len(req.demos))
    base = int(req.settings.get("novel_seed", 100_000)) + 10_000 * req.run_seed
    specs = []
    for i in range(n):
        d = req.demos[i]
        if "cup_position" in d.extras:
            cp = d.extras["cup_position"].double().numpy()
            cq = d.extras["cup_quaternion"].double().numpy()
            opts = {"cup_trajectory": (tuple(map(_t, cp)), tuple(map(_t, cq)))}
            desc = {"demo": i}
        else:
            if d.action is None or d.goal_pose is None:
                raise ValueError(
                    f"trunk_retrieval: demonstration {i} has no action (start lengths) or goal pose"
                )
            opts = {
                "start_lengths": _t(d.action[0]),
                "goal_pose": (_t(d.goal_pose.position), _t(d.goal_pose.quaternion)),
            }
            desc = {"demo": i, "goal_position": list(_t(d.goal_pose.position))}
        specs.append(EpisodeSpec("trunk_retrieval", i, base + i, opts, desc))
    return specs


@register_condition("trunk_novel")
def _trunk_novel(req: ConditionRequest) -> list[EpisodeSpec]:
    """New start / goal postures or cup trajectories (module docstring)."""
    from lfd_torch.sim.trunk.env import NOMINAL_GOAL, NOMINAL_START, TrunkTrackEnv

    n = int(req.settings.get("n_episodes", 50))
    if n < 1:
        raise ValueError(f"eval.condition_params.trunk_novel.n_episodes must be >= 1, got {n}")
    base = int(req.settings.get("novel_seed", 100_000)) + 10_000 * req.run_seed + 1000
    env = req.env
    specs = []
    for i in range(n):
        if isinstance(env, TrunkTrackEnv):
            specs.append(
                EpisodeSpec("trunk_novel", i, base + i, {"cup_seed": base + i}, {"cup_seed": base + i})
            )
            continue
        rng = np.random.default_rng([base, i])
        u0 = env.draw_lengths(NOMINAL_START, rng)
        ug = env.draw_lengths(NOMINAL_GOAL, rng)
        specs.append(
            EpisodeSpec(
                "trunk_novel",
                i,
                base + i,
                {"start_lengths": _t(u0), "goal_lengths": _t(ug)},
                {"goal_lengths": list(_t(ug))},
            )
        )
    return specs
