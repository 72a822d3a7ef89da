"""Franka Emika Panda MJCF, generated from Franka's published kinematic and inertial parameters.

Sources and licence
-------------------
* Kinematics: Franka Control Interface (FCI) documentation, "Robot and interface specifications",
  Denavit-Hartenberg parameters in Craig's (modified DH) convention, joint position / torque limits
  (https://frankaemika.github.io/docs/control_parameters.html). Numerical facts from a public data
  sheet; no Franka file is copied.
* Inertial parameters: C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, "Dynamic
  Identification of the Franka Emika Panda Robot With Retrieval of Feasible Parameters Using
  Penalty-Based Optimization", IEEE RA-L 4(4), 2019, Table (masses, centres of mass and inertia
  tensors in the DH link frames). Published numbers, restated here.
* Collision geometry: written by the lfd_torch authors (capsules / cylinders sized to enclose the
  links), not derived from Franka's meshes.

The MJCF text produced by this module is part of lfd_torch and released under lfd_torch's MIT licence.

Frames
------
Body ``panda_link{i}`` carries frame ``i`` of the modified DH table: the transform from frame
``i-1`` to frame ``i`` is ``RotX(alpha) TransX(a) RotZ(q_i) TransZ(d)``, i.e. a body position
``(a, -sin(alpha) d, cos(alpha) d)`` and orientation ``RotX(alpha)`` with the joint about local z.
The flange frame is ``TransZ(0.107)`` from frame 7. Below the flange sits the wrist force/torque
sensor body ``panda_ft_sensor`` (its site ``ft_site`` lies on the flange surface) carrying a fixed tool
whose tip is the end-effector site ``ee_site``; tasks attach the held part to body ``held_part``,
whose frame coincides with ``ee_site``. The tool frame is rotated by ``TOOL_YAW`` (-pi/4) about the
flange z axis, as Franka's hand is, so that at :data:`Q_HOME` the EE frame is x = world +x,
y = world -y, z = world -z (pointing down).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import axis_angle_to_quat

__all__ = [
    "DH_PARAMS",
    "FLANGE_D",
    "JOINT_LOWER",
    "JOINT_UPPER",
    "TORQUE_LIMITS",
    "VELOCITY_LIMITS",
    "JOINT_DAMPING",
    "JOINT_ARMATURE",
    "LINK_INERTIALS",
    "TOOL_LENGTH",
    "TOOL_YAW",
    "Q_HOME",
    "JOINT_NAMES",
    "ACTUATOR_NAMES",
    "LINK_NAMES",
    "EE_SITE",
    "FT_SITE",
    "FT_FORCE_SENSOR",
    "FT_TORQUE_SENSOR",
    "FT_BODY",
    "TOOL_BODY",
    "HELD_PART_BODY",
    "ROBOT_BASE_BODY",
    "DEFAULT_OPTION_XML",
    "panda_body_xml",
    "build_scene_xml",
    "load_scene",
]

# --- Franka FCI, modified DH (Craig): rows (a [m], d [m], alpha [rad]) for joints 1..7 -------------
DH_PARAMS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
)
#: Flange offset along z of frame 7 [m] (FCI: a=0, d=0.107, alpha=0).
FLANGE_D: float = 0.107

# --- Franka FCI limits ----------------------------------------------------------------------------
JOINT_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
JOINT_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
TORQUE_LIMITS = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
VELOCITY_LIMITS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])

# Joint viscous damping [Nm s/rad] and reflected rotor inertia (armature) [kg m^2]: modelling choices
# (Franka does not publish them); small enough that the controllers, not the model, set the damping.
JOINT_DAMPING = np.array([0.5, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2])
JOINT_ARMATURE = np.array([0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05])

# --- Gaz et al. 2019 (RA-L): mass [kg], com [m], inertia (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) [kg m^2] --------
LINK_INERTIALS: tuple[tuple[float, tuple[float, float, float], tuple[float, ...]], ...] = (
    (
        0.629769,
        (-0.041018, -0.00014, 0.049974),
        (0.00315, 0.00388, 0.004285, 8.2904e-07, 0.00015, 8.2299e-06),
    ),
    (
        4.970684,
        (0.003875, 0.002081, -0.04762),
        (0.70337, 0.70661, 0.0091170, -0.00013900, 0.0067720, 0.019169),
    ),
    (
        0.646926,
        (-0.003141, -0.02872, 0.003495),
        (0.0079620, 0.028110, 0.025995, -0.0039250, 0.010254, 0.00070400),
    ),
    (
        3.228604,
        (0.027518, 0.039252, -0.066502),
        (0.037242, 0.036155, 0.010830, -0.0047610, -0.011396, -0.012805),
    ),
    (
        3.587895,
        (-0.05317, 0.104419, 0.027454),
        (0.025853, 0.019552, 0.028323, 0.0077960, -0.0013320, 0.0086410),
    ),
    (
        1.225946,
        (-0.011953, 0.041065, -0.038437),
        (0.035549, 0.029474, 0.008627, -0.0021170, -0.0040370, 0.00022900),
    ),
    (
        1.666555,
        (0.060149, -0.014117, -0.010517),
        (0.0019640, 0.0043540, 0.005433, 0.00010900, -0.0011580, 0.00034100),
    ),
    (
        0.735522,
        (0.010517, -0.004252, 0.061597),
        (0.012516, 0.010027, 0.004815, -0.00042800, -0.0011960, -0.00074100),
    ),
)

# --- our tool ---------------------------------------------------------------------------------------
#: Flange-to-EE-site distance [m] (F/T sensor 30 mm + adapter 70 mm).
TOOL_LENGTH: float = 0.10
#: Rotation of the tool (and EE) frame about the flange z axis [rad].
TOOL_YAW: float = -math.pi / 4

#: Home configuration [rad], shape (7,): EE about 0.5 m above the base, pointing down.
Q_HOME = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])

JOINT_NAMES: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
ACTUATOR_NAMES: tuple[str, ...] = tuple(f"panda_motor{i}" for i in range(1, 8))
LINK_NAMES: tuple[str, ...] = tuple(f"panda_link{i}" for i in range(0, 8))
ROBOT_BASE_BODY = "panda_link0"
FT_BODY = "panda_ft_sensor"
TOOL_BODY = FT_BODY  # the tool is rigid with the sensor's measuring side
HELD_PART_BODY = "held_part"
EE_SITE = "ee_site"
FT_SITE = "ft_site"
FT_FORCE_SENSOR = "ft_force"
FT_TORQUE_SENSOR = "ft_torque"

#: Physics defaults: 1 kHz, implicit-in-velocity integration (stable with joint damping), elliptic
#: friction cones. Tasks pass their own ``option_xml`` to change solver / contact settings.
DEFAULT_OPTION_XML = (
    '<option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10" gravity="0 0 -9.81"/>'
)

# Collision primitives per link in the link's DH frame: (type, attribute string).
_LINK_GEOMS: tuple[tuple[tuple[str, str], ...], ...] = (
    (("cylinder", 'pos="-0.04 0 0.07" size="0.085 0.07"'),),
    (("capsule", 'fromto="0 0 -0.19 0 0 -0.02" size="0.06"'),),
    (
        ("capsule", 'fromto="0 0 -0.06 0 0 0.06" size="0.06"'),
        ("capsule", 'fromto="0 0 0 0 -0.19 0" size="0.06"'),
    ),
    (
        ("capsule", 'fromto="0 0 -0.15 0 0 -0.04" size="0.06"'),
        ("capsule", 'fromto="0.0825 0 -0.05 0.0825 0 0.05" size="0.055"'),
    ),
    (
        ("capsule", 'fromto="0 0 -0.05 0 0 0.05" size="0.055"'),
        ("capsule", 'fromto="0 0 0 -0.0825 0.12 0" size="0.055"'),
    ),
    (
        ("capsule", 'fromto="0 0 -0.27 0 0 -0.06" size="0.05"'),
        ("capsule", 'fromto="0 0.08 -0.16 0 0.08 -0.06" size="0.04"'),
    ),
    (
        ("capsule", 'fromto="0 0 -0.045 0 0 0.03" size="0.05"'),
        ("capsule", 'fromto="0 0 0 0.088 0 0" size="0.045"'),
    ),
    (("cylinder", 'fromto="0 0 -0.04 0 0 0.095" size="0.045"'),),
)
_X_AXIS = np.array([1.0, 0.0, 0.0])
_LINK_RGBA = ("0.95 0.95 0.95 1", "0.3 0.3 0.32 1")


def _fmt(x: Sequence[float] | np.ndarray) -> str:
    return " ".join(f"{float(v):.10g}" for v in x)


def _link_body_open(i: int) -> str:
    """Opening tag + inertial + joint + geoms of ``panda_link{i}`` (i in 1..7), nested in link i-1."""
    a, d, alpha = DH_PARAMS[i - 1]
    pos = (a, -math.sin(alpha) * d, math.cos(alpha) * d)
    mass, com, inertia = LINK_INERTIALS[i]
    lines = [
        f'<body name="panda_link{i}" pos="{_fmt(pos)}" quat="{_fmt(axis_angle_to_quat(_X_AXIS, alpha))}">',
        f'  <inertial pos="{_fmt(com)}" mass="{mass}" fullinertia="{_fmt(inertia)}"/>',
        f'  <joint name="panda_joint{i}" class="panda" range="{JOINT_LOWER[i - 1]} {JOINT_UPPER[i - 1]}" '
        f'damping="{JOINT_DAMPING[i - 1]}" armature="{JOINT_ARMATURE[i - 1]}" '
        f'actuatorfrcrange="{-TORQUE_LIMITS[i - 1]} {TORQUE_LIMITS[i - 1]}"/>',
    ]
    for k, (gtype, attrs) in enumerate(_LINK_GEOMS[i]):
        lines.append(
            f'  <geom name="panda_link{i}_col{k}" class="panda_col" type="{gtype}" {attrs} '
            f'rgba="{_LINK_RGBA[(i + k) % 2]}"/>'
        )
    return "\n".join(lines)


def panda_body_xml(
    held_part_xml: str = "",
    base_pos: Sequence[float] = (0.0, 0.0, 0.0),
    base_quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
) -> str:
    """MJCF ``<body>`` tree of the Panda + F/T sensor + tool, to be placed inside ``<worldbody>``.

    :param held_part_xml: geoms / sites / an ``<inertial>`` (and child bodies without joints) written
        in the EE-site frame; placed inside body ``held_part``. Mass of the part comes from its geoms
        (``mass=`` or ``density=``) or its inertial element.
    :param base_pos: position of ``panda_link0`` in the world [m], shape (3,).
    :param base_quat: orientation of ``panda_link0`` (w, x, y, z), shape (4,).
    :returns: XML text of the ``panda_link0`` body.
    """
    if len(base_pos) != 3 or len(base_quat) != 4:
        raise ValueError(f"base_pos must have 3 and base_quat 4 entries, got {base_pos}, {base_quat}")
    m0, com0, i0 = LINK_INERTIALS[0]
    parts = [
        f'<body name="panda_link0" childclass="panda" pos="{_fmt(base_pos)}" quat="{_fmt(base_quat)}">',
        f'<inertial pos="{_fmt(com0)}" mass="{m0}" fullinertia="{_fmt(i0)}"/>',
    ]
    for k, (gtype, attrs) in enumerate(_LINK_GEOMS[0]):
        parts.append(
            f'<geom name="panda_link0_col{k}" class="panda_col" type="{gtype}" {attrs} '
            f'rgba="{_LINK_RGBA[0]}"/>'
        )
    for i in range(1, 8):
        parts.append(_link_body_open(i))
    # Flange: F/T sensor body (measuring side) rigid with the tool; site on the flange surface.
    c, s = math.cos(TOOL_YAW / 2), math.sin(TOOL_YAW / 2)
    parts.append(
        "\n".join(
            [
                f'<body name="{FT_BODY}" pos="0 0 {FLANGE_D}" quat="{_fmt((c, 0.0, 0.0, s))}">',
                f'  <site name="{FT_SITE}" pos="0 0 0" size="0.005" rgba="1 0 0 0.5" group="4"/>',
                '  <geom name="ft_sensor_col" class="panda_col" type="cylinder" pos="0 0 0.015" '
                'size="0.035 0.015" mass="0.25" rgba="0.2 0.2 0.2 1"/>',
                '  <geom name="tool_col" class="panda_col" type="cylinder" fromto="0 0 0.03 0 0 '
                f'{TOOL_LENGTH - 0.005}" size="0.02" mass="0.15" rgba="0.55 0.55 0.6 1"/>',
                f'  <site name="{EE_SITE}" pos="0 0 {TOOL_LENGTH}" size="0.004" rgba="0 1 0 0.5" group="4"/>',
                f'  <body name="{HELD_PART_BODY}" childclass="main" pos="0 0 {TOOL_LENGTH}">',
                held_part_xml,
                "  </body>",
                "</body>",
            ]
        )
    )
    parts.append("</body>" * 8)
    return "\n".join(parts)


def build_scene_xml(
    worldbody_xml: str = "",
    held_part_xml: str = "",
    *,
    option_xml: str | None = None,
    default_xml: str = "",
    asset_xml: str = "",
    contact_xml: str = "",
    extra_xml: str = "",
    base_pos: Sequence[float] = (0.0, 0.0, 0.0),
    base_quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    model_name: str = "lfd_torch_panda_scene",
    offscreen_size: tuple[int, int] = (640, 480),
) -> str:
    """Full MJCF of a scene: Panda + F/T sensor + tool + held part + the task's world bodies.

    :param worldbody_xml: extra ``<worldbody>`` children (floor, table, fixtures, lights, cameras).
        No floor is added by the robot: the task decides. ``panda_link0`` never collides with the
        world body.
    :param held_part_xml: contents of body ``held_part`` (frame = ``ee_site``), see :func:`panda_body_xml`.
    :param option_xml: a full ``<option .../>`` element (may contain ``<flag>``); defaults to
        :data:`DEFAULT_OPTION_XML` (1 kHz, implicitfast, elliptic cone, impratio 10).
    :param default_xml: extra children of the top-level ``<default>`` (e.g. task contact classes).
    :param asset_xml: children of ``<asset>`` (textures, materials).
    :param contact_xml: children of ``<contact>`` (``<pair>``, ``<exclude>``).
    :param extra_xml: further top-level sections (``<equality>``, ``<tendon>``, extra ``<sensor>`` ...).
    :param base_pos: robot base position [m], shape (3,).
    :param base_quat: robot base orientation (w, x, y, z), shape (4,).
    :param model_name: ``<mujoco model=...>``.
    :param offscreen_size: (width, height) of the offscreen framebuffer for :mod:`lfd_torch.sim.render`.
    :returns: MJCF text; compile with ``mujoco.MjModel.from_xml_string``.
    """
    option = DEFAULT_OPTION_XML if option_xml is None else option_xml
    motors = "\n".join(
        f'<motor name="{a}" joint="{j}" gear="1" ctrllimited="true" ctrlrange="{-t} {t}"/>'
        for a, j, t in zip(ACTUATOR_NAMES, JOINT_NAMES, TORQUE_LIMITS, strict=True)
    )
    w, h = offscreen_size
    return f"""<mujoco model="{model_name}">
<compiler angle="radian" autolimits="true"/>
{option}
<size memory="64M"/>
<visual><global offwidth="{int(w)}" offheight="{int(h)}"/><quality shadowsize="2048"/></visual>
<default>
  <default class="panda">
    <joint type="hinge" axis="0 0 1" limited="true"/>
    <default class="panda_col">
      <geom contype="1" conaffinity="1" condim="3" group="0" friction="0.8 0.005 0.0001"/>
    </default>
  </default>
  {default_xml}
</default>
<asset>
  {asset_xml}
</asset>
<worldbody>
{panda_body_xml(held_part_xml, base_pos, base_quat)}
{worldbody_xml}
</worldbody>
<contact>
  <exclude body1="world" body2="panda_link0"/>
  <exclude body1="panda_link0" body2="panda_link1"/>
  <exclude body1="panda_link0" body2="panda_link2"/>
  <exclude body1="panda_link3" body2="panda_link5"/>
  <exclude body1="panda_link5" body2="panda_link7"/>
  <exclude body1="panda_link6" body2="{FT_BODY}"/>
  <exclude body1="panda_link6" body2="{HELD_PART_BODY}"/>
  <exclude body1="panda_link7" body2="{HELD_PART_BODY}"/>
  <exclude body1="{FT_BODY}" body2="{HELD_PART_BODY}"/>
  {contact_xml}
</contact>
<actuator>
{motors}
</actuator>
<sensor>
  <force name="{FT_FORCE_SENSOR}" site="{FT_SITE}"/>
  <torque name="{FT_TORQUE_SENSOR}" site="{FT_SITE}"/>
</sensor>
{extra_xml}
</mujoco>
"""


def load_scene(worldbody_xml: str = "", held_part_xml: str = "", **kwargs: object) -> mujoco.MjModel:
    """Compile :func:`build_scene_xml` (same arguments) into an ``MjModel``.

    :raises ValueError: when MuJoCo rejects the XML (the message carries MuJoCo's error).
    """
    xml = build_scene_xml(worldbody_xml, held_part_xml, **kwargs)  # type: ignore[arg-type]
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as err:
        raise ValueError(f"MuJoCo could not compile the Panda scene: {err}") from err
