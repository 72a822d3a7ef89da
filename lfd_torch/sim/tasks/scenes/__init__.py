"""Scene builders of the assembly tasks: primitives only, stiff contacts; one module per task.

Every builder returns a :class:`SceneSpec`: the task's ``<worldbody>`` children (table, fixture,
obstacles, cameras, lights), the held part (written in the end-effector frame of
:mod:`lfd_torch.sim.robot`: z axis along the tool, pointing *down* at the nominal pose), contact
exclusions, and the names the env needs (fixture body, part site, expected-contact geoms).

Frames
------
* **World**: robot base at the origin on a table whose top is ``z = 0``; z up.
* **Fixture frame** (body ``fixture``): origin at the *goal point of the part site* (the point on
  the held part that must reach the goal: the peg tip at the goal depth, the board's / cover's
  bottom centre when seated); z up. Moving the fixture (``model.body_pos`` / ``body_quat``) moves
  the goal.
* **Goal frame** (what demonstrations record as ``goal_pose``): the end-effector (``ee_site``) pose
  when the part is at the goal, = fixture frame rotated by pi about x (EE z down), shifted up by the
  part-site offset.

The same held-part XML is used with the Panda (:func:`lfd_torch.sim.robot.panda.build_scene_xml`)
and with the robot-free *floating* carrier (:func:`floating_scene_xml`) that the contact-realism
tests use.

Modules: :mod:`~lfd_torch.sim.tasks.scenes.common` (:class:`SceneSpec`, frame names, the floating
carrier), :mod:`~lfd_torch.sim.tasks.scenes.peg` (peg-in-hole), :mod:`~lfd_torch.sim.tasks.scenes.pcb`
(PCB insertion, v0 and v1), :mod:`~lfd_torch.sim.tasks.scenes.snap_fit` (snap-fit). Every name is
importable from this package as before the split.
"""

from __future__ import annotations

from lfd_torch.sim.tasks.scenes.common import FIXTURE_BODY, PART_SITE, SceneSpec, floating_scene_xml
from lfd_torch.sim.tasks.scenes.pcb import PCBSpec, pcb_insertion_scene
from lfd_torch.sim.tasks.scenes.peg import PEG_ALU_30, PEG_STEEL_15, PegSpec, peg_in_hole_scene
from lfd_torch.sim.tasks.scenes.snap_fit import SnapFitSpec, snap_fit_scene

__all__ = [
    "SceneSpec",
    "PegSpec",
    "PEG_STEEL_15",
    "PEG_ALU_30",
    "peg_in_hole_scene",
    "PCBSpec",
    "pcb_insertion_scene",
    "SnapFitSpec",
    "snap_fit_scene",
    "floating_scene_xml",
    "FIXTURE_BODY",
    "PART_SITE",
]
