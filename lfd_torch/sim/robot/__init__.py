"""Torque-controlled Franka Emika Panda for MuJoCo scenes: model builder, names, IK, wrench convention.

Interface for the task / demonstrator code (``lfd_torch.sim.tasks``)
====================================================================

Building a scene
----------------
::

    from lfd_torch.sim.robot import build_scene_xml, load_scene, PandaHandles, Q_HOME

    xml = build_scene_xml(
        worldbody_xml=TABLE_AND_FIXTURES_XML,     # children of <worldbody> (floor, lights, cameras ...)
        held_part_xml=PEG_GEOMS_XML,              # geoms in the EE-site frame, inside body "held_part"
        option_xml=None,                          # full <option .../>; default DEFAULT_OPTION_XML
        default_xml="", asset_xml="", contact_xml="", extra_xml="",
        base_pos=(0, 0, 0), base_quat=(1, 0, 0, 0),
    )
    model = mujoco.MjModel.from_xml_string(xml)    # or load_scene(...) with the same arguments
    h = PandaHandles.from_model(model)             # qpos/dof/actuator/site/sensor addresses

* No floor is added: the task adds it. ``panda_link0`` is excluded from colliding with the world body.
* The held part: write geoms (with ``mass=`` or ``density=``; class defaults are MuJoCo's ``main``
  class, the Panda's defaults do not leak in) in the EE-site frame (z = tool axis, pointing away
  from the flange). They are welded to the tool: the part's weight enters ``qfrc_bias`` and so the
  gravity compensation, and is removed from the F/T reading (see :mod:`.wrench`).
* Physics default: ``timestep=0.001`` (1 kHz), ``integrator=implicitfast``, elliptic cone, impratio 10.
  Contact solref / solimp of the parts are the task's choice (pass classes via ``default_xml``).
* Robot collision geoms use ``contype=conaffinity=1``, group 0, names ``panda_link{i}_col{k}``,
  ``ft_sensor_col``, ``tool_col``; a task that wants the robot out of contact filtering can use
  ``contact_xml`` excludes.

Names (constants exported here)
-------------------------------
* joints :data:`JOINT_NAMES` = ``panda_joint1..7``; actuators :data:`ACTUATOR_NAMES` =
  ``panda_motor1..7`` (motor, gear 1, ``ctrlrange`` = +-:data:`TORQUE_LIMITS` = (87,87,87,87,12,12,12) Nm).
* bodies ``panda_link0..7``, sensor / tool body :data:`FT_BODY` = ``panda_ft_sensor``, held part
  :data:`HELD_PART_BODY` = ``held_part``.
* sites :data:`EE_SITE` = ``ee_site`` (tool tip = held-part frame, :data:`TOOL_LENGTH` = 0.10 m from
  the flange), :data:`FT_SITE` = ``ft_site`` (flange surface).
* sensors :data:`FT_FORCE_SENSOR` = ``ft_force``, :data:`FT_TORQUE_SENSOR` = ``ft_torque`` (raw).
* :data:`Q_HOME` (7,) = (0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4): EE at (0.307, 0, 0.490) m in the base
  frame, EE axes x = +x, y = -y, z = -z (pointing down), quaternion (0, 1, 0, 0).
* limits :data:`JOINT_LOWER`, :data:`JOINT_UPPER`, :data:`VELOCITY_LIMITS` (Franka FCI).

Resetting at an EE pose
-----------------------
``solve_ik(model, pos, quat, q_init=Q_HOME) -> IKResult(q, success, pos_error, rot_error, iterations)``
(MuJoCo damped least squares with null-space posture bias, joint-limit clamping, seeded restarts;
uses a scratch ``MjData``). Then ``set_joint_state(model, data, res.q)`` writes ``qpos``/``qvel`` at the
robot's addresses and calls ``mj_forward``. For batched / differentiable IK use
:class:`lfd_torch.sim.kinematics.PandaKinematics.inverse_kinematics`.

Wrench convention
-----------------
``contact_wrench(model, data) -> (6,)``: ``[f; m]`` is the contact wrench exerted **by the
environment on the held part** (tool included), with the weight of the sensor-distal subtree removed
(quasi-static), force in **world axes**, moment in world axes **about the EE site point**. Pressing
down on a table gives ``f_z > 0``. ``contact_wrench_from_contacts`` computes the same quantity exactly
from the contact list (ground truth / clean recording). ``world_to_frame(w, R)`` re-expresses it in a
task frame (e.g. the hole frame of seed 003 eq. 6). Record demonstrations in this convention: the
impedance controller's feed-forward (seed 000 eq. 10, ``- J^T w_ff``) and the admittance action
(seed 003 eq. 1-3, desired ``f_d``) take wrenches in the very same convention, so replaying a recorded
wrench as feed-forward pushes the part the way the demonstration pushed.

Controllers live in :mod:`lfd_torch.sim.controllers` (Cartesian impedance, admittance, joint
impedance); they write ``data.ctrl`` at the actuator addresses and read ``qfrc_bias`` for gravity /
Coriolis compensation. Call them between ``mj_step1`` and ``mj_step2`` (or use their ``step(data, n)``)
so that kinematics and ``qfrc_bias`` belong to the current state. Settable online:
``CartesianImpedanceController.set_gains(gains, ramp_steps)`` / ``set_target(pos, quat, wrench_ff)`` /
attributes ``q_null``, ``pos_d``, ``quat_d``; ``AdmittanceController.set_desired_wrench(a5)``,
``frame_rotation`` (validated property), ``set_admittance(mass, damping, stiffness)``;
``JointImpedanceController.apply_offset(delta)``. Offscreen rendering: :mod:`lfd_torch.sim.render`
(``render_png(model, data, path, camera=...)``; EGL or OSMesa, headless).

Notes to the owner of ``lfd_torch/sim/__init__.py``: import from ``lfd_torch.sim.robot`` /
``lfd_torch.sim.controllers`` / ``lfd_torch.sim.kinematics`` / ``lfd_torch.sim.render`` directly;
nothing here needs re-exporting, but feel free to.
"""

from lfd_torch.sim.robot.handles import PandaHandles, ee_pose, ee_velocity, set_joint_state
from lfd_torch.sim.robot.ik import IKResult, solve_ik
from lfd_torch.sim.robot.panda import (
    ACTUATOR_NAMES,
    DEFAULT_OPTION_XML,
    DH_PARAMS,
    EE_SITE,
    FLANGE_D,
    FT_BODY,
    FT_FORCE_SENSOR,
    FT_SITE,
    FT_TORQUE_SENSOR,
    HELD_PART_BODY,
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    LINK_NAMES,
    Q_HOME,
    ROBOT_BASE_BODY,
    TOOL_BODY,
    TOOL_LENGTH,
    TORQUE_LIMITS,
    VELOCITY_LIMITS,
    build_scene_xml,
    load_scene,
    panda_body_xml,
)
from lfd_torch.sim.robot.wrench import (
    contact_wrench,
    contact_wrench_from_contacts,
    raw_ft_reading,
    world_to_frame,
)

__all__ = [
    "ACTUATOR_NAMES",
    "DEFAULT_OPTION_XML",
    "DH_PARAMS",
    "EE_SITE",
    "FLANGE_D",
    "FT_BODY",
    "FT_FORCE_SENSOR",
    "FT_SITE",
    "FT_TORQUE_SENSOR",
    "HELD_PART_BODY",
    "IKResult",
    "JOINT_LOWER",
    "JOINT_NAMES",
    "JOINT_UPPER",
    "LINK_NAMES",
    "PandaHandles",
    "Q_HOME",
    "ROBOT_BASE_BODY",
    "TOOL_BODY",
    "TOOL_LENGTH",
    "TORQUE_LIMITS",
    "VELOCITY_LIMITS",
    "build_scene_xml",
    "contact_wrench",
    "contact_wrench_from_contacts",
    "ee_pose",
    "ee_velocity",
    "load_scene",
    "panda_body_xml",
    "raw_ft_reading",
    "set_joint_state",
    "solve_ik",
    "world_to_frame",
]
