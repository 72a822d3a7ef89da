r"""A continuum trunk modelled after Festo's Bionic Handling Assistant (BHA), in MuJoCo.

MuJoCo has no continuum primitive, so each of the three segments is a chain of ``n_links`` short rigid
links. Every link hangs on its parent by a **ball joint** (bending and torsion, with a rotational
spring ``bend_stiffness`` [N m / rad] and damping) and a **slide joint** along its own axis (extension,
spring ``axial_stiffness`` [N / m]); the springs stand for the elastic polyamide bellows. Each segment
carries three **spatial tendons**, the "air chambers", at the segment's chamber radius ``d_s`` and
angles 0, 120, 240 deg about the segment axis, routed through a site at every link's top plane (the
first site sits on the parent's top plane). A tendon's length is the chamber's outer length (the BHA's
cable potentiometers measure exactly that). Each chamber is driven by a MuJoCo ``position`` actuator
on its tendon (``kp`` [N / m], ``kv`` [N s / m]): the commanded *actuated length* is ``ctrl``, and the
chamber force is ``kp (ctrl - l) - kv dl/dt``. Pressure -> length is thus a stiff servo, which is the
BHA's length controller of seed 004 Fig. 1b in one element; a deformation by an external force shows
as a chamber-force mismatch, which the compliance mode of :mod:`lfd_torch.sim.trunk.env` uses.

With equal springs in every link of a segment, the three length constraints leave the joint energy
``sum_k k |beta_k|^2`` to be minimised, whose minimiser bends every link by the same angle: the chain
approximates a **constant-curvature** (CC) segment by itself. :func:`constant_curvature_fk` is the CC
kinematics of the BHA literature (Rolf & Steil, IROS 2012, seed 004 ref. [8]; Webster & Jones, IJRR
2010) from the three chamber lengths of each segment, and :func:`cc_comparison` measures how far the
simulated chain is from it (README: Continuum trunk robot).

Geometry (``TrunkSpec`` defaults): three segments with chamber radii 0.100 / 0.093 / 0.079 m (the
BHA's conically tapering segments, Mahl, Hildebrandt & Sawodny, IEEE T-RO 30(4), 2014, as quoted in
issue 15), rest length 0.2 m and actuated lengths in [0.1, 0.3] m, upright on a base at the origin
(``+z``), an end-effector 0.05 m above the last link.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import axis_angle_to_quat, quat_mul, quat_to_matrix

__all__ = [
    "TrunkSpec",
    "trunk_mjcf",
    "build_trunk_model",
    "constant_curvature_fk",
    "segment_cc_parameters",
    "CHAMBER_ANGLES",
    "EE_SITE",
    "EE_BODY",
]

#: the chambers' angles about each segment axis [rad]
CHAMBER_ANGLES = np.array([0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0])
EE_SITE = "ee"
EE_BODY = "ee_body"


@dataclass(frozen=True)
class TrunkSpec:
    """Parameters of the trunk model (module docstring); every length in metres.

    :ivar radii: chamber radius ``d_s`` of each segment (distance of the chambers from the axis).
    :ivar rest_length: segment length with all springs relaxed.
    :ivar length_range: (min, max) actuated chamber length (the actuators' ``ctrlrange``).
    :ivar n_links: links per segment.
    :ivar segment_mass: mass of each segment [kg] (spread over its links).
    :ivar ee_mass: mass of the end-effector [kg]. :ivar ee_offset: EE site above the last link.
    :ivar bend_stiffness: ball-joint spring [N m / rad]. :ivar bend_damping: [N m s / rad].
    :ivar axial_stiffness: slide-joint spring [N / m]. :ivar axial_damping: [N s / m].
    :ivar kp: chamber servo stiffness [N / m]. :ivar kv: chamber servo damping [N s / m].
    :ivar armature: joint armature (reflected inertia) added for the integrator's stability.
    :ivar timestep: physics step [s]. :ivar gravity: gravity along -z [m / s^2].
    """

    radii: tuple[float, float, float] = (0.100, 0.093, 0.079)
    rest_length: float = 0.2
    length_range: tuple[float, float] = (0.1, 0.3)
    n_links: int = 6
    segment_mass: tuple[float, float, float] = (0.2, 0.15, 0.1)
    ee_mass: float = 0.05
    ee_offset: float = 0.05
    bend_stiffness: float = 20.0
    bend_damping: float = 0.3
    axial_stiffness: float = 3000.0
    axial_damping: float = 10.0
    kp: float = 2000.0
    kv: float = 40.0
    armature: float = 0.002
    timestep: float = 0.002
    gravity: float = 9.81
    slide_range: tuple[float, float] = field(default=(-0.02, 0.02))

    def __post_init__(self) -> None:
        if len(self.radii) != 3 or any(not r > 0 for r in self.radii):
            raise ValueError(f"TrunkSpec.radii must be three positive radii [m], got {self.radii}")
        lo, hi = self.length_range
        if not 0 < lo < self.rest_length < hi:
            raise ValueError(
                f"TrunkSpec.length_range must satisfy 0 < min < rest_length={self.rest_length} < max, "
                f"got {self.length_range}"
            )
        if self.n_links < 2:
            raise ValueError(f"TrunkSpec.n_links must be >= 2, got {self.n_links}")
        for name in ("bend_stiffness", "axial_stiffness", "kp", "timestep"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TrunkSpec.{name} must be > 0, got {getattr(self, name)}")

    @property
    def link_height(self) -> float:
        return self.rest_length / self.n_links

    @property
    def n_actuators(self) -> int:
        return 9

    @property
    def rest_lengths(self) -> np.ndarray:
        """(9,) the actuated lengths of the straight trunk."""
        return np.full(9, self.rest_length)


def _f(x: float) -> str:
    return f"{x:.6g}"


def trunk_mjcf(spec: TrunkSpec = TrunkSpec(), *, with_cup: bool = False) -> str:
    """The MJCF text of the trunk (module docstring). ``with_cup`` adds a mocap "cup" (visual only)."""
    h = spec.link_height
    lines: list[str] = []
    tendons: list[str] = []
    actuators: list[str] = []
    lines.append('<body name="base" pos="0 0 0">')
    lines.append('<geom type="cylinder" size="0.13 0.01" pos="0 0 -0.01" rgba="0.3 0.3 0.3 1"/>')
    # anchor sites of segment 0's chambers on the base
    for i, a in enumerate(CHAMBER_ANGLES):
        r = spec.radii[0]
        lines.append(
            f'<site name="s0_c{i}_anchor" pos="{_f(r * np.cos(a))} {_f(r * np.sin(a))} 0" size="0.004"/>'
        )
    depth = 1
    sites: dict[tuple[int, int], list[str]] = {
        (s, i): [f"s{s}_c{i}_anchor"] for s in range(1) for i in range(3)
    }
    colors = ("0.85 0.55 0.2 1", "0.8 0.65 0.3 1", "0.75 0.75 0.45 1")
    for s in range(3):
        r = spec.radii[s]
        m_link = spec.segment_mass[s] / spec.n_links
        for k in range(spec.n_links):
            pos = "0 0 0" if (s == 0 and k == 0) else f"0 0 {_f(h)}"
            lines.append(f'<body name="s{s}_l{k}" pos="{pos}">')
            lines.append(
                f'<joint name="s{s}_l{k}_ball" type="ball" stiffness="{_f(spec.bend_stiffness)}" '
                f'damping="{_f(spec.bend_damping)}" armature="{_f(spec.armature)}"/>'
            )
            lines.append(
                f'<joint name="s{s}_l{k}_slide" type="slide" axis="0 0 1" '
                f'stiffness="{_f(spec.axial_stiffness)}" damping="{_f(spec.axial_damping)}" '
                f'armature="{_f(spec.armature)}" limited="true" '
                f'range="{_f(spec.slide_range[0])} {_f(spec.slide_range[1])}"/>'
            )
            lines.append(
                f'<geom type="cylinder" size="{_f(0.6 * r)} {_f(0.5 * h * 0.9)}" pos="0 0 {_f(0.5 * h)}" '
                f'mass="{_f(m_link)}" rgba="{colors[s]}"/>'
            )
            for i, a in enumerate(CHAMBER_ANGLES):
                name = f"s{s}_c{i}_l{k}"
                lines.append(
                    f'<site name="{name}" pos="{_f(r * np.cos(a))} {_f(r * np.sin(a))} {_f(h)}" '
                    'size="0.004"/>'
                )
                sites[(s, i)].append(name)
            if k == spec.n_links - 1 and s < 2:
                rn = spec.radii[s + 1]
                for i, a in enumerate(CHAMBER_ANGLES):
                    name = f"s{s + 1}_c{i}_anchor"
                    lines.append(
                        f'<site name="{name}" pos="{_f(rn * np.cos(a))} {_f(rn * np.sin(a))} '
                        f'{_f(h)}" size="0.004"/>'
                    )
                    sites[(s + 1, i)] = [name]
            depth += 1
    # end-effector on the last link
    lines.append(f'<body name="{EE_BODY}" pos="0 0 {_f(h)}">')
    lines.append(
        f'<geom type="cylinder" size="0.03 {_f(0.5 * spec.ee_offset)}" pos="0 0 {_f(0.5 * spec.ee_offset)}" '
        f'mass="{_f(spec.ee_mass)}" rgba="0.2 0.4 0.8 1"/>'
    )
    lines.append(f'<site name="{EE_SITE}" pos="0 0 {_f(spec.ee_offset)}" size="0.01" rgba="1 0 0 1"/>')
    lines.append("</body>")
    lines.extend(["</body>"] * depth)
    lo, hi = spec.length_range
    for s in range(3):
        for i in range(3):
            name = f"s{s}_c{i}"
            pts = "".join(f'<site site="{n}"/>' for n in sites[(s, i)])
            tendons.append(f'<spatial name="{name}" width="0.003">{pts}</spatial>')
            actuators.append(
                f'<position name="{name}" tendon="{name}" kp="{_f(spec.kp)}" kv="{_f(spec.kv)}" '
                f'ctrlrange="{_f(lo)} {_f(hi)}" ctrllimited="true"/>'
            )
    cup = ""
    if with_cup:
        cup = (
            '<body name="cup" mocap="true" pos="0.3 0 0.5"><geom type="cylinder" size="0.03 0.04" '
            'contype="0" conaffinity="0" rgba="0.8 0.1 0.1 0.6"/></body>'
        )
    return f"""<mujoco model="bha_trunk">
  <compiler angle="radian"/>
  <option timestep="{_f(spec.timestep)}" gravity="0 0 {_f(-spec.gravity)}"
    integrator="implicitfast" jacobian="dense"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    {"".join(lines)}
    {cup}
  </worldbody>
  <tendon>{"".join(tendons)}</tendon>
  <actuator>{"".join(actuators)}</actuator>
</mujoco>"""


def build_trunk_model(spec: TrunkSpec = TrunkSpec(), *, with_cup: bool = False) -> mujoco.MjModel:
    """Compile :func:`trunk_mjcf` (the springs' reference is the straight trunk)."""
    return mujoco.MjModel.from_xml_string(trunk_mjcf(spec, with_cup=with_cup))


def segment_cc_parameters(lengths: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Constant-curvature parameters of one segment from its three chamber lengths.

    Chamber ``i`` at angle ``alpha_i`` and radius ``d`` has length ``l_i = L - theta d cos(alpha_i - phi)``
    for a segment of arc length ``L`` bent by ``theta`` towards the direction ``phi``; hence
    ``L = mean(l)``, ``theta (cos phi, sin phi) = -(2 / (3 d)) sum_i l_i (cos alpha_i, sin alpha_i)``.

    :param lengths: (..., 3) chamber lengths. :param radius: chamber radius ``d``.
    :return: arc length L (...), bending angle theta (...) >= 0, direction phi (...).
    """
    l = np.asarray(lengths, float)
    L = l.mean(-1)
    cx = -(2.0 / (3.0 * radius)) * (l * np.cos(CHAMBER_ANGLES)).sum(-1)
    cy = -(2.0 / (3.0 * radius)) * (l * np.sin(CHAMBER_ANGLES)).sum(-1)
    return L, np.hypot(cx, cy), np.arctan2(cy, cx)


def constant_curvature_fk(
    lengths: np.ndarray, spec: TrunkSpec = TrunkSpec()
) -> tuple[np.ndarray, np.ndarray]:
    """Tip pose of the constant-curvature trunk (Rolf & Steil 2012; no torsion) for 9 chamber lengths.

    Each segment is an arc of length ``L`` bent by ``theta`` towards ``phi`` (see
    :func:`segment_cc_parameters`): relative translation ``(L / theta) (1 - cos theta) (cos phi,
    sin phi)`` in the plane and ``(L / theta) sin theta`` along the axis, rotation ``theta`` about
    ``(-sin phi, cos phi, 0)``. The EE site is ``spec.ee_offset`` further along the last axis.

    :param lengths: (9,) or (B, 9) chamber lengths, segment-major (segment s, chamber i at ``3 s + i``).
    :return: positions (..., 3), quaternions (..., 4) (w, x, y, z) in the base frame.
    """
    l = np.asarray(lengths, float)
    single = l.ndim == 1
    l = np.atleast_2d(l)
    if l.shape[-1] != 9:
        raise ValueError(f"lengths must have shape (9,) or (B, 9), got {np.asarray(lengths).shape}")
    B = l.shape[0]
    p = np.zeros((B, 3))
    q = np.tile([1.0, 0.0, 0.0, 0.0], (B, 1))
    for s in range(3):
        L, th, ph = segment_cc_parameters(l[:, 3 * s : 3 * s + 3], spec.radii[s])
        small = th < 1e-9
        th_s = np.where(small, 1.0, th)
        rho = np.where(small, 0.0, (1 - np.cos(th)) / th_s)
        sz = np.where(small, 1.0, np.sin(th) / th_s)
        t_loc = np.stack([L * rho * np.cos(ph), L * rho * np.sin(ph), L * sz], -1)
        axis = np.stack([-np.sin(ph), np.cos(ph), np.zeros_like(ph)], -1)
        q_loc = np.stack([axis_angle_to_quat(axis[b], th[b]) for b in range(B)])
        for b in range(B):
            p[b] = p[b] + quat_to_matrix(q[b]) @ t_loc[b]
            q[b] = quat_mul(q[b], q_loc[b])
    for b in range(B):
        p[b] = p[b] + quat_to_matrix(q[b]) @ np.array([0.0, 0.0, spec.ee_offset])
    if single:
        return p[0], q[0]
    return p, q
