"""Peg-in-hole (seed 003 sec. 5.1): a cylindrical peg into a 35 mm deep round hole.

* Hole: a ring of 32 boxes (48 for the 30 mm peg) whose inscribed circle is the bore, 1 mm x 45 deg
  lead-in chamfer, flat floor. Default diametral clearance 0.1 mm (15 mm steel peg), see
  :data:`~lfd_torch.sim.tasks.scenes.PEG_STEEL_15`; the task docs give the clearance study.
* Start: peg tip ``start_height`` above the bore top (above the chamfer), lateral error uniform in
  +-0.1 mm and angular error uniform in +-4 deg about a random horizontal axis through the tip (seed
  003); ``reset(options={"initial_error": {"lateral": (dx, dy), "angle_deg": a, "axis_deg": phi}})``
  sets it exactly (tilt ``a`` about the horizontal axis at azimuth ``phi`` in the hole frame).
* Actions (``action_mode``): ``"force"`` (default) -- seed 003's desired 5-D wrench
  ``[fx, fy, fz, mx, my]`` in the hole frame (x, y horizontal, z up = out of the hole), project
  convention (environment on part): pressing into the hole is ``fz > 0``, bounds ``[-5, -5, 20, -0.5,
  -0.5]`` .. ``[5, 5, 30, 0.5, 0.5]``; executed by the admittance controller (seed 003 eq. 1-3, 125 Hz)
  over the 1 kHz impedance; policy at 2 Hz, ``N_max = 60`` steps. ``"pose"`` / ``"delta"``: see
  :class:`~lfd_torch.sim.tasks.base.AssemblyEnv`.
* Observations (``observation_mode``): ``"hole_state"`` (default) -- seed 003 eq. 6
  ``[fx, fy, fz, mx, my, p_z, delta p_z]`` (wrench as above, moment about the EE site = peg root,
  insertion depth of the tip ``p_z`` [m] and its change over the last step); ``"default"`` (33-d).
* Reward: seed 003 eq. 8-9, ``-1/N_max + delta p_z / H + r_end`` with ``r_end = +1`` on success
  (``p_z > H`` = goal depth), ``-1`` on excessive force (70 N / 4 Nm), else 0.
* Success: tip depth >= ``goal_depth`` (default 30 mm of the 35 mm bore). Goal frame (``goal_pos`` /
  ``goal_quat``): the EE pose with the tip at that depth.
* Fixed-force baseline (``f_d = [0, 0, 25, 0, 0]``, measured, see :mod:`lfd_torch.sim.tasks`):
  succeeds up to 2-3 deg initial angular error and jams from 3.5 deg on (15 mm steel peg, 0.1 mm).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from types import MappingProxyType
from typing import Any

import gymnasium as gym
import numpy as np

from lfd_torch.sim.controllers.admittance import SEED003_ACTION_HIGH, SEED003_ACTION_LOW
from lfd_torch.sim.controllers.cartesian_impedance import ImpedanceGains
from lfd_torch.sim.robot.wrench import world_to_frame
from lfd_torch.sim.tasks.base import (
    EE_DOWN,
    AssemblyEnv,
    FailureReason,
    TaskConfig,
    option_vector,
    quat_from_axis_angle,
    quat_mul,
)
from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams
from lfd_torch.sim.tasks.scenes import PEG_ALU_30, PEG_STEEL_15, PegSpec, SceneSpec, peg_in_hole_scene

__all__ = ["PegInHoleEnv", "PEGS"]

#: Named pegs: the seed-003 task and its transfer task (second size and material).
PEGS: dict[str, PegSpec] = {"steel15": PEG_STEEL_15, "alu30": PEG_ALU_30}


class PegInHoleEnv(AssemblyEnv):
    """Seed 003's peg-in-hole task (see the module docstring).

    :param peg: ``"steel15"`` (default), ``"alu30"`` or a :class:`PegSpec`.
    :param clearance: override the peg's diametral clearance [m].
    :param goal_depth: success depth of the peg tip below the bore top [m].
    :param start_height: initial height of the peg tip above the bore top [m].
    :param lateral_error / angular_error_deg: bounds of the random initial error.
    :param contact: contact parameters (default the stiff set).
    :param config / kwargs: :class:`TaskConfig` fields (``action_mode``, ``policy_rate`` ...).
    """

    action_modes = ("force", "pose", "delta")
    observation_modes = ("hole_state", "default")
    config_defaults = MappingProxyType(
        {
            "policy_rate": 2.0,
            "max_episode_time": 30.0,
            "action_mode": "force",
            "observation_mode": "hole_state",
        }
    )

    def __init__(
        self,
        peg: str | PegSpec = "steel15",
        *,
        clearance: float | None = None,
        goal_depth: float = 0.030,
        start_height: float = 0.004,
        lateral_error: float = 1e-4,
        angular_error_deg: float = 4.0,
        contact: ContactParams = STIFF_CONTACT,
        config: TaskConfig | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        spec = PEGS[peg] if isinstance(peg, str) else peg
        if clearance is not None:
            spec = replace(spec, clearance=float(clearance))
        self.peg = spec
        self.contact = contact
        self.goal_depth = float(goal_depth)
        self.start_height = float(start_height)
        self.lateral_error = float(lateral_error)
        self.angular_error_deg = float(angular_error_deg)
        super().__init__(config, render_mode, **kwargs)
        self.n_max = self.max_policy_steps

    def _make_scene(self) -> SceneSpec:
        return peg_in_hole_scene(self.peg, self.contact)

    reset_options = (*AssemblyEnv.reset_options, "initial_error")
    _INITIAL_ERROR_KEYS = ("lateral", "angle_deg", "axis_deg")

    # ------------------------------------------------------------------ episode set-up
    def _validated_task_options(self, options: dict[str, Any]) -> dict[str, Any]:
        err = options.get("initial_error")
        if err is None:
            return options
        if not isinstance(err, Mapping):
            raise ValueError(
                f"reset option 'initial_error' must be a dict with keys {list(self._INITIAL_ERROR_KEYS)}, "
                f"got {type(err).__name__}"
            )
        unknown = sorted(str(k) for k in set(err) - set(self._INITIAL_ERROR_KEYS))
        if unknown:
            raise ValueError(
                f"reset option 'initial_error': unknown key(s) {unknown}; the keys are "
                f"{list(self._INITIAL_ERROR_KEYS)}"
            )
        checked: dict[str, Any] = {}
        if "lateral" in err:
            lateral = option_vector(err["lateral"], "reset option 'initial_error' lateral", 2)
            checked["lateral"] = (float(lateral[0]), float(lateral[1]))
        for k in ("angle_deg", "axis_deg"):
            if k in err:
                checked[k] = float(option_vector([err[k]], f"reset option 'initial_error' {k}", 1)[0])
        return {**options, "initial_error": checked}

    def _sample_start(self, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        err = options.get("initial_error")
        rng = self.np_random
        if err is None:
            r = self.lateral_error * np.sqrt(rng.uniform())
            phi = rng.uniform(0, 2 * np.pi)
            lateral = (r * np.cos(phi), r * np.sin(phi))
            angle = rng.uniform(-self.angular_error_deg, self.angular_error_deg)
            axis_deg = rng.uniform(0.0, 180.0)
        else:
            lateral = tuple(err.get("lateral", (0.0, 0.0)))
            angle = float(err.get("angle_deg", 0.0))
            axis_deg = float(err.get("axis_deg", 0.0))
        self.initial_error = {
            "lateral": (float(lateral[0]), float(lateral[1])),
            "angle_deg": float(angle),
            "axis_deg": float(axis_deg),
        }
        ax = np.radians(axis_deg)
        q_rel = quat_from_axis_angle(np.array([np.cos(ax), np.sin(ax), 0.0]), np.radians(angle))
        tip = np.array([lateral[0], lateral[1], self.peg.chamfer + self.start_height])
        return self.fixture_to_ee_pose(tip, q_rel)

    def _reset_task(self, options: dict[str, Any]) -> None:
        # the inner impedance of the "pose"/"delta" modes starts compliant (seed 000 assembling gains)
        self.driver.set_gains(ImpedanceGains.assembling())

    # ------------------------------------------------------------------ task geometry
    def _in_assembly_zone(self, p_fix: np.ndarray) -> bool:
        return bool(np.hypot(p_fix[0], p_fix[1]) < self.peg.radius + 0.004 and p_fix[2] < 0.03)

    def _goal_point(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.goal_depth])

    def _insertion_depth(self) -> float:
        return float(-self.part_in_fixture()[2])

    def _is_success(self) -> bool:
        return self._insertion_depth() >= self.goal_depth

    # ------------------------------------------------------------------ actions / observations
    def _task_action_space(self) -> gym.spaces.Box:
        return gym.spaces.Box(
            SEED003_ACTION_LOW.astype(np.float64), SEED003_ACTION_HIGH.astype(np.float64), dtype=np.float64
        )

    def _apply_task_action(self, a: np.ndarray) -> None:
        self.driver.set_desired_wrench(a, self.fixture_rot)

    def hole_wrench(self) -> np.ndarray:
        """Wrench on the peg in hole axes (environment on part, moment about the EE site), (6,)."""
        return world_to_frame(self.driver.wrench(), self.fixture_rot)

    def _task_observation(self, probe: bool = False) -> np.ndarray:
        if probe:
            return np.zeros(7)
        w = self.hole_wrench()
        pz = self._insertion_depth()
        return np.array([w[0], w[1], w[2], w[3], w[4], pz, pz - self._prev_depth])

    def _reward(self, success: bool, failure: FailureReason) -> float:
        pz = self._insertion_depth()
        r = -1.0 / self.n_max + (pz - self._prev_depth) / self.peg.depth
        if success:
            r += 1.0
        elif failure == FailureReason.EXCESSIVE_FORCE:
            r -= 1.0
        return r

    def nominal_start_quat(self) -> np.ndarray:
        """EE orientation aligned with the hole axis."""
        return quat_mul(self.model.body_quat[self._fixture], EE_DOWN)
