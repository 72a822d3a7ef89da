"""A small policy FOR THE TESTS ONLY: replays the first demonstration, mapped to the episode's frames.

Positions are the demonstration's, moved rigidly with the goal (case) frame; the start is blended
from the new initial position into the demonstration over the approaching phase. One plan point per
command step, stiffness by the demonstration's phase label, the demonstration's feed-forward wrench.
It lets the rollout runner, pipeline and launchers be tested without the project's policies.
"""

from __future__ import annotations

import torch

from lfd_torch.data import DemonstrationSet
from lfd_torch.geometry import quaternion as Q
from lfd_torch.policies.base import Command, EpisodeFrames, ImpedanceObservation, Plan, Policy


class ReplayPolicy(Policy):
    name = "replay"

    def __init__(self, demo_index: int = 0, stop_at: int | None = None) -> None:
        self.demo_index = demo_index
        self.stop_at = stop_at  # raise a stop_reason at this step (tests the stop path)

    def fit(self, demos: DemonstrationSet) -> ReplayPolicy:
        d = demos[self.demo_index]
        self.pos = d.ee_position.double()
        self.quat = d.ee_quaternion.double()
        self.phase = d.phase.long()
        self.ff = d.action[:, 7:13].double() if d.action is not None else torch.zeros(len(d), 6)
        self.goal = d.goal_pose
        return self

    def plan(self, frames: EpisodeFrames) -> Plan:
        g0, g1 = self.goal, frames.goal
        q_rel = Q.quat_mul(g1.quaternion.double(), Q.quat_conj(g0.quaternion.double()))
        r = Q.quat_to_matrix(q_rel)
        pos = (self.pos - g0.position.double()) @ r.T + g1.position.double()
        quat = Q.quat_mul(q_rel.expand_as(self.quat), self.quat)
        n_app = int((self.phase == 0).sum())
        s = torch.zeros(len(pos), 1, dtype=torch.float64)
        s[:n_app, 0] = torch.linspace(1.0, 0.0, n_app, dtype=torch.float64)
        pos = pos + s * (frames.initial.position.double() - pos[0])
        return Plan(pos, quat, self.phase.clone(), ("approaching", "assembling"), {"ff": self.ff})

    def start(self, plan: Plan) -> None:
        self._plan = plan
        self._k = 0

    def command(self, observation: ImpedanceObservation) -> Command:
        p = self._plan
        k = min(self._k, len(p.positions) - 1)
        self._k += 1
        stop = "test_stop" if self.stop_at is not None and k >= self.stop_at else None
        ph = int(p.phase[k])
        return Command(
            position=p.positions[k],
            quaternion=p.quaternions[k],
            k_pos=6000.0 if ph == 0 else 3000.0,
            wrench_ff=p.extras["ff"][k],
            phase=p.phase_names[ph],
            waypoint=k,
            done=self._k >= len(p.positions),
            stop_reason=stop,
        )
