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
* Safety envelope (``workspace``, :class:`PegWorkspace`, force mode): with ``K_P = 0`` (seed 003
  eq. 2) a desired lateral force or moment without a contact to balance it makes the commanded pose
  drift without bound (random / SB3-SAC exploration drove the arm into the table at 150-1500 N). As a
  real cell's safety limits do, the *commanded* pose of the admittance controller is bounded to a
  region around the hole, checked at every outer update (125 Hz) before the command is applied:
  commanded peg tip within ``lateral`` (5 mm) of the hole axis, commanded peg axis within
  ``tilt_deg`` (10 deg) of the hole axis, commanded tip between ``below_floor`` (10 mm) under the
  hole floor and ``height`` (15 mm) above the bore top. A command that would leave it is not applied
  and the episode ends at once (``terminated``, ``failure_reason = "left_workspace"``,
  ``failure_detail`` says which bound). A start outside the envelope is refused at reset
  (``ValueError``). ``workspace=None`` disables it (the unbounded behaviour, for comparisons only).
* Observations (``observation_mode``): ``"hole_state"`` (default) -- seed 003 eq. 6
  ``[fx, fy, fz, mx, my, p_z, delta p_z]``: wrench as above (moment about the EE site = peg root),
  the MDP depth ``p_z = clip(d, 0, H)`` of the tip depth ``d`` below the bore top (``H`` = goal
  depth) and its change over the last step. Clipping bounds ``|delta p_z| / H <= 1`` per step (a peg
  pulled far out of the hole cannot lose, or regain, more than the full depth), and reward and
  observation use the same ``p_z`` (the reward is a function of the state). ``info["insertion_depth"]``
  stays the raw tip depth ``d`` [m] (negative above the bore). ``"default"``: the 33-d observation.
* Reward: seed 003 eq. 8-9, ``r = -1/N_max + delta p_z / H + r_end`` with ``r_end = +1`` on success
  (``d >= H``, i.e. ``p_z = H``), ``-1`` on any failure that ends the episode (excessive force 70 N /
  4 Nm, leaving the safety envelope, physics instability, an aborting collision), 0 otherwise (time
  limit included). Every step's reward lies in seed 003's range ``[-1/N_max - 2, -1/N_max + 2]``.
* Success: tip depth ``d >= goal_depth`` (default 30 mm of the 35 mm bore) with the tip inside the
  bore (an SB3-SAC exploration episode once "succeeded" 71 mm beside the block). Goal frame (``goal_pos``
  / ``goal_quat``): the EE pose with the tip at that depth.
* Fixed-force baseline (``f_d = [0, 0, 25, 0, 0]``, measured, see :mod:`lfd_torch.sim.tasks`):
  succeeds up to 2-3 deg initial angular error and jams from 3.5 deg on (15 mm steel peg, 0.1 mm).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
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
    quat_to_mat,
)
from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams
from lfd_torch.sim.tasks.monitor import FixtureZone
from lfd_torch.sim.tasks.scenes import PEG_ALU_30, PEG_STEEL_15, PegSpec, SceneSpec, peg_in_hole_scene

__all__ = ["PegInHoleEnv", "PegWorkspace", "PEGS"]

#: Named pegs: the seed-003 task and its transfer task (second size and material).
PEGS: dict[str, PegSpec] = {"steel15": PEG_STEEL_15, "alu30": PEG_ALU_30}


@dataclass(frozen=True)
class PegWorkspace:
    """Safety envelope around the hole that bounds the commanded pose (force mode, see the module doc).

    All bounds are on the admittance controller's *commanded* EE pose, mapped to the peg tip in the
    hole frame (origin on the axis at the bore top, z up):

    :param lateral: largest horizontal distance of the commanded tip from the hole axis [m]. 5 mm:
        far beyond clearance + chamfer (0.05 + 1 mm), so no state from which the peg can still enter
        is cut off, and short of the peg radius (7.5 mm).
    :param tilt_deg: largest angle between the commanded peg axis and the hole axis [deg]. 10 deg:
        above seed 003's training (+-4 deg) and test (0-8 deg) initial errors.
    :param height: largest height of the commanded tip above the bore top [m]. 15 mm: the start is
        ``chamfer + start_height`` = 5 mm above it.
    :param below_floor: how far the commanded tip may go under the hole floor [m] (the command runs
        ahead of the peg by ``force / stiffness`` when it presses: 30 N on the 6000 N/m inner
        impedance is 5 mm). 10 mm.
    """

    lateral: float = 0.005
    tilt_deg: float = 10.0
    height: float = 0.015
    below_floor: float = 0.010

    def __post_init__(self) -> None:
        for name in ("lateral", "tilt_deg", "height", "below_floor"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"PegWorkspace.{name} must be a positive finite number, got {v!r}")
        if self.tilt_deg >= 90.0:
            raise ValueError(f"PegWorkspace.tilt_deg must be below 90 deg, got {self.tilt_deg}")


class PegInHoleEnv(AssemblyEnv):
    """Seed 003's peg-in-hole task (see the module docstring).

    :param peg: ``"steel15"`` (default), ``"alu30"`` or a :class:`PegSpec`.
    :param clearance: override the peg's diametral clearance [m].
    :param goal_depth: success depth of the peg tip below the bore top [m].
    :param start_height: initial height of the peg tip above the bore top [m].
    :param lateral_error / angular_error_deg: bounds of the random initial error.
    :param contact: contact parameters (default the stiff set).
    :param workspace: the safety envelope of the force mode (:class:`PegWorkspace`, or a mapping of
        its fields); None disables it.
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
        workspace: PegWorkspace | Mapping[str, float] | None = PegWorkspace(),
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
        if isinstance(workspace, Mapping):
            workspace = PegWorkspace(**workspace)
        elif workspace is not None and not isinstance(workspace, PegWorkspace):
            raise TypeError(
                f"workspace must be a PegWorkspace, a mapping or None, got {type(workspace).__name__}"
            )
        self.workspace: PegWorkspace | None = workspace
        if not 0.0 < self.goal_depth <= spec.depth:
            raise ValueError(f"goal_depth must be in (0, bore depth {spec.depth}] m, got {self.goal_depth}")
        super().__init__(config, render_mode, **kwargs)
        self.n_max = self.max_policy_steps
        self._bore_radius = spec.radius + spec.clearance / 2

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
        if self.cfg.action_mode == "force" and self.workspace is not None:
            reason = self.workspace_violation(*self.initial_pose)
            if reason is not None:
                raise ValueError(
                    f"start pose outside the safety envelope ({reason}): reduce the initial error or "
                    "widen workspace="
                )

    # ------------------------------------------------------------------ safety envelope
    def _tip_and_tilt_cosine(self, pos: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, float]:
        """The peg tip of an EE pose in the hole frame (3,) [m] and the cosine of the angle between
        the peg axis and the hole axis."""
        r = quat_to_mat(quat)
        axis = r[:, 2]  # the peg axis (EE z, root -> tip)
        tip = self.fixture_rot.T @ (
            np.asarray(pos, float) + r @ self.spec_scene.part_offset - self.fixture_pos
        )
        return tip, float(axis @ self._hole_axis)

    def envelope_coordinates(self, pos: np.ndarray, quat: np.ndarray) -> tuple[float, float, float]:
        """The safety envelope's coordinates of an EE pose (world, (3,) and (4,) w-x-y-z): the peg tip's
        distance from the hole axis [m], the angle between the peg axis and the hole axis [deg] and the
        tip's height above the bore top [m] (negative inside the bore)."""
        tip, cos_t = self._tip_and_tilt_cosine(pos, quat)
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, cos_t))))
        return math.hypot(tip[0], tip[1]), tilt, float(tip[2])

    def workspace_violation(self, pos: np.ndarray, quat: np.ndarray) -> str | None:
        """Which bound of :attr:`workspace` an EE pose (world, (3,) and (4,) w-x-y-z) breaks, or None."""
        ws = self.workspace
        if ws is None:
            return None
        tip, cos_t = self._tip_and_tilt_cosine(pos, quat)
        lat = math.hypot(tip[0], tip[1])
        if lat > ws.lateral:
            return f"commanded tip {lat * 1e3:.2f} mm off the hole axis (limit {ws.lateral * 1e3:g} mm)"
        if cos_t < self._cos_tilt:
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, cos_t))))
            return f"commanded tilt {tilt:.2f} deg (limit {ws.tilt_deg:g} deg)"
        if tip[2] > ws.height:
            return f"commanded tip {tip[2] * 1e3:.2f} mm above the bore top (limit {ws.height * 1e3:g} mm)"
        if tip[2] < -(self.peg.depth + ws.below_floor):
            return (
                f"commanded tip {(-tip[2] - self.peg.depth) * 1e3:.2f} mm under the hole floor "
                f"(limit {ws.below_floor * 1e3:g} mm)"
            )
        return None

    @property
    def _hole_axis(self) -> np.ndarray:
        """Peg axis direction (world) when aligned with the hole: the goal EE z axis (3,)."""
        return self.goal_rot[:, 2]

    @property
    def _cos_tilt(self) -> float:
        assert self.workspace is not None
        return math.cos(math.radians(self.workspace.tilt_deg))

    def _monitor(self, i: int) -> bool:
        stop = super()._monitor(i)
        adm = self.driver.admittance if self.cfg.action_mode == "force" else None
        if (
            adm is not None
            and adm.violation is not None
            and self.failure != FailureReason.PHYSICS_INSTABILITY
        ):
            # the controller refused a command in this physics step (before its contact forces were
            # read): the envelope is the cause, whatever else this step's monitor saw
            self.failure = FailureReason.LEFT_WORKSPACE
            self.failure_detail = f"{adm.violation} at t = {self.data.time:.4f} s"
            return True
        return stop

    # ------------------------------------------------------------------ task geometry
    def _in_assembly_zone(self, p_fix: np.ndarray) -> bool:
        return bool(np.hypot(p_fix[0], p_fix[1]) < self.peg.radius + 0.004 and p_fix[2] < 0.03)

    def _assembly_zone(self) -> FixtureZone:
        # the bounds of _in_assembly_zone, the same expressions
        return FixtureZone(hi=(math.inf, math.inf, 0.03), radius=self.peg.radius + 0.004)

    def _goal_point(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.goal_depth])

    def _insertion_depth(self) -> float:
        return float(-self.part_in_fixture()[2])

    def _is_success(self) -> bool:
        # at the goal depth *inside the bore* (a peg lowered beside the block is not inserted)
        p = self.part_in_fixture()
        return bool(-p[2] >= self.goal_depth and math.hypot(p[0], p[1]) < self._bore_radius)

    # ------------------------------------------------------------------ actions / observations
    def _task_action_space(self) -> gym.spaces.Box:
        return gym.spaces.Box(
            SEED003_ACTION_LOW.astype(np.float64), SEED003_ACTION_HIGH.astype(np.float64), dtype=np.float64
        )

    def _apply_task_action(self, a: np.ndarray) -> None:
        self.driver.set_desired_wrench(a, self.fixture_rot)
        adm = self.driver.admittance
        assert adm is not None
        adm.workspace = None if self.workspace is None else self.workspace_violation

    def hole_wrench(self) -> np.ndarray:
        """Wrench on the peg in hole axes (environment on part, moment about the EE site), (6,)."""
        return world_to_frame(self.driver.wrench(), self.fixture_rot)

    def mdp_depth(self, depth: float | None = None) -> float:
        """Seed 003's ``p_z``: the tip depth below the bore top clipped to ``[0, H]`` (``H`` = goal depth).

        :param depth: a raw tip depth [m] (default: the current one).
        """
        d = self._insertion_depth() if depth is None else float(depth)
        return min(max(d, 0.0), self.goal_depth)

    def _task_observation(self, probe: bool = False) -> np.ndarray:
        if probe:
            return np.zeros(7)
        w = self.hole_wrench()
        pz = self.mdp_depth()
        return np.array([w[0], w[1], w[2], w[3], w[4], pz, pz - self.mdp_depth(self._prev_depth)])

    def _reward(self, success: bool, failure: FailureReason) -> float:
        dp = self.mdp_depth() - self.mdp_depth(self._prev_depth)
        r = -1.0 / self.n_max + dp / self.goal_depth
        if success:
            r += 1.0
        elif failure not in (FailureReason.NONE, FailureReason.TIMEOUT):
            r -= 1.0
        return r

    def nominal_start_quat(self) -> np.ndarray:
        """EE orientation aligned with the hole axis."""
        return quat_mul(self.model.body_quat[self._fixture], EE_DOWN)
