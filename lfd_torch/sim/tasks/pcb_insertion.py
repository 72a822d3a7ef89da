"""PCB-like two-phase insertion (seed 000 sec. 3.1).

The held board (60 x 40 x 1.6 mm, two edge notches) approaches from a random initial pose to the
pre-assembly pose above a mouse-like bottom case, then is inserted: down between the case's long
walls (0.5 mm clearance, 1.5 mm lead-in), slid under the holder lip (slot 0.5 mm higher than the
board) and pressed down so its notches go over two locating pins (0.5 mm clearance) until it is
seated on four standoffs. The structured-light camera's holder (a post, an arm and the camera) and
a cable duct stand near the approach path: a trajectory that leaves the demonstrated envelope hits
them (an unexpected collision, with time and geom pair in ``info``).

* Frames: fixture frame = goal of the board's bottom centre (see :mod:`~lfd_torch.sim.tasks.scenes`);
  :meth:`PCBInsertionEnv.pre_assembly_pose` and ``goal_pos`` / ``goal_quat`` give the EE poses.
* Actions: ``"pose"`` (default, 14-d: EE position, quaternion, feed-forward wrench in the project
  convention, impedance phase 0 = approaching 6000 N/m ... 1 = assembling 3000 N/m: ``k_pos`` linear
  in the phase, the other gains by the seed 000 rule of :mod:`lfd_torch.impedance`) or ``"delta"``.
* Success: board bottom within 0.3 mm of the seat, centred within the pin clearance, tilt < 1 deg.
* ``randomize_goal=True`` moves the case +-2 cm in x / y and +-15 deg in yaw at each reset;
  ``reset(options={"goal": (pos, yaw)})`` sets it; ``options={"initial_pose": (pos, quat)}`` the start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from lfd_torch.sim.tasks.base import AssemblyEnv, TaskConfig, quat_from_axis_angle, quat_mul
from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams
from lfd_torch.sim.tasks.monitor import FixtureZone
from lfd_torch.sim.tasks.scenes import PCBSpec, SceneSpec, pcb_insertion_scene

__all__ = ["PCBInsertionEnv", "PinMargins"]


@dataclass(frozen=True)
class PinMargins:
    """How closely a board path passes the locating pins (:meth:`PCBInsertionEnv.pin_margins`) [m].

    :ivar over_pins: smallest height of the board bottom above the pin tops while the notches are
        *not* over the pins (``|x| or |y| > clearance / 2``), the board is inside the case and has not yet
        dropped past the pin tops for the last time; < 0 means the path runs the board into the pin tops.
        NaN when the path never does this.
    :ivar drop_offset: the larger of ``|x|``, ``|y|`` where the board bottom last crosses the pin-top
        height going down (the notches must be within ``clearance / 2`` there). NaN without a crossing.
    :ivar pin_clearance: ``clearance / 2``, the ``drop_offset`` limit.
    """

    over_pins: float
    drop_offset: float
    pin_clearance: float


class PCBInsertionEnv(AssemblyEnv):
    """Seed 000's PCB assembly task (see the module docstring).

    :param clearance: board-to-case / notch-to-pin / slot clearance [m] (0.5 mm nominal; the paper's
        tolerance is 0.5 +- 0.1 mm).
    :param pcb: full :class:`PCBSpec` (overrides ``clearance``).
    :param pre_assembly_height: height of the board bottom above the case walls at the pre-assembly
        pose [m].
    """

    action_modes = ("pose", "delta")
    observation_modes = ("default",)
    config_defaults = MappingProxyType(
        {"policy_rate": 50.0, "max_episode_time": 30.0, "action_mode": "pose", "force_limit": 60.0}
    )

    goal_offset_range = 0.02
    goal_yaw_range_deg = 15.0

    def __init__(
        self,
        clearance: float = 0.0005,
        *,
        pcb: PCBSpec | None = None,
        pre_assembly_height: float = 0.015,
        contact: ContactParams = STIFF_CONTACT,
        config: TaskConfig | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        self.pcb = pcb or PCBSpec(clearance=float(clearance))
        self.contact = contact
        self.pre_assembly_height = float(pre_assembly_height)
        super().__init__(config, render_mode, **kwargs)

    def _make_scene(self) -> SceneSpec:
        return pcb_insertion_scene(self.pcb, self.contact)

    # ------------------------------------------------------------------ poses

    def pre_assembly_point(self) -> np.ndarray:
        """Board-bottom position of the pre-assembly pose in the fixture frame (3,)."""
        return np.array([-self.pcb.slide, 0.0, self.pcb.wall_height + self.pre_assembly_height])

    def pre_assembly_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Nominal pre-assembly EE pose (world): above the case entry, aligned with the goal."""
        return self.fixture_to_ee_pose(self.pre_assembly_point())

    def _sample_start(self, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        rng = self.np_random
        post = self.fixture_pos[:2] + np.array([-0.09, 0.19])
        for _ in range(100):
            rel = np.array([rng.uniform(-0.17, -0.07), rng.uniform(-0.13, 0.13), rng.uniform(0.10, 0.22)])
            p = self.fixture_pos + rel
            if np.linalg.norm(p[:2] - post) > 0.07:
                break
        yaw = np.radians(rng.uniform(-30.0, 30.0))
        tilt_axis = rng.normal(size=2)
        tilt = np.radians(rng.uniform(0.0, 12.0))
        q_rel = quat_mul(
            quat_from_axis_angle(np.array([0, 0, 1.0]), yaw),
            quat_from_axis_angle(np.array([tilt_axis[0], tilt_axis[1], 0.0]), tilt),
        )
        _, q = self.fixture_to_ee_pose(np.zeros(3), q_rel)
        return p, q

    # ------------------------------------------------------------------ task geometry
    def _in_assembly_zone(self, p_fix: np.ndarray) -> bool:
        s = self.pcb
        return bool(
            -s.length / 2 - s.slide - 0.006 < p_fix[0] < s.length / 2 + 0.006
            and abs(p_fix[1]) < s.width / 2 + 0.006
            and p_fix[2] < s.wall_height + 0.01
        )

    def _assembly_zone(self) -> FixtureZone:
        s = self.pcb  # the bounds of _in_assembly_zone, the same expressions
        w = s.width / 2 + 0.006
        return FixtureZone(
            lo=(-s.length / 2 - s.slide - 0.006, -w, -math.inf),
            hi=(s.length / 2 + 0.006, w, s.wall_height + 0.01),
        )

    def pin_margins(self, part_points: np.ndarray) -> PinMargins:
        """Margins of a path of part-site fixture points ``(N, 3)`` (e.g. :meth:`ee_to_fixture` of a plan
        or of a demonstration) to the locating pins: see :class:`PinMargins`."""
        p = np.asarray(part_points, float)
        if p.ndim != 2 or p.shape[-1] != 3 or p.shape[0] < 2:
            raise ValueError(f"part_points must be (N >= 2, 3), got {p.shape}")
        s = self.pcb
        half = s.clearance / 2
        z = p[:, 2] - s.pin_height
        down = np.flatnonzero((z[:-1] >= 0) & (z[1:] < 0))
        if down.size:
            k = int(down[-1])
            a = z[k] / (z[k] - z[k + 1])  # linear interpolation to the crossing
            xy = p[k, :2] + a * (p[k + 1, :2] - p[k, :2])
            drop = float(np.abs(xy).max())
            before = np.arange(p.shape[0]) <= k
        else:
            drop = float("nan")
            before = np.ones(p.shape[0], dtype=bool)
        # before the final drop (afterwards the notches straddle the pins and the board may touch their sides)
        inside = before & (p[:, 2] < s.wall_height) & (np.abs(p[:, 1]) < s.width / 2)
        off_pins = inside & (np.maximum(np.abs(p[:, 0]), np.abs(p[:, 1])) > half)
        over = float(z[off_pins].min()) if off_pins.any() else float("nan")
        return PinMargins(over, drop, half)

    def _insertion_depth(self) -> float:
        """Depth of the board bottom below the case wall tops [m] (= wall height when seated)."""
        return float(self.pcb.wall_height - self.part_in_fixture()[2])

    def seated(self) -> bool:
        """Board on its standoffs, over the pins, level."""
        p = self.part_in_fixture()
        r22 = float(self.part_rotation_in_fixture()[2, 2])
        tilt = math.degrees(math.acos(min(1.0, max(-1.0, r22))))
        c = self.pcb.clearance
        return bool(p[2] < 3e-4 and abs(p[0]) < c / 2 + 2e-4 and abs(p[1]) < c / 2 + 2e-4 and tilt < 1.0)

    def _is_success(self) -> bool:
        return self.seated()
