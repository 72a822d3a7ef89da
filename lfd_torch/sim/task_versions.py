"""Frozen task versions: every parameter that defines a published task version, and its fingerprint.

A task version (DESIGN.md, "Task versions") is its geometry, contact parameters, teacher, limits and
demonstration seeds. :func:`pcb_parameters` collects them for the PCB task (the scene's MJCF
pieces, the :class:`~lfd_torch.sim.tasks.scenes.PCBSpec`, contact parameters, the env's defaults and
assembly-zone speed limit, the teacher's :class:`~lfd_torch.sim.demonstrators.DemoStyle` and approach
clearance, the demonstration seeds of the experiments), and :func:`pcb_fingerprint` hashes them;
``tests/sim/test_pcb_v1.py`` holds v1's hash and ``tests/sim/test_pcb_v2.py`` v2's, so a change to any
of them fails a test and has to become a new version. v2 adds the teacher's robot-link clearance and
its hold at the seat (:data:`~lfd_torch.sim.tasks.pcb_insertion.PCB_VERSION_KEYS_V2`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any

from lfd_torch.sim.demonstrators import TEACHER_STYLES
from lfd_torch.sim.tasks.pcb_insertion import (
    FEATURE_GROUPS,
    PCB_VERSION_KEYS_V2,
    PCB_VERSIONS,
    PCBInsertionEnv,
)

__all__ = ["DEMONSTRATION_SEEDS", "pcb_parameters", "pcb_fingerprint"]

#: the demonstration sets of the seed 000 experiments (conf/dataset/pcb_demonstrator.yaml and the
#: experiments' ``seed`` sweep): set ``s`` records candidates from seed ``s * seed_stride`` on
DEMONSTRATION_SEEDS: dict[str, Any] = {
    "seed_stride": 1000,
    "n_demos": 9,
    "sets": [0, 1, 2, 3, 4],
    "fps": 100.0,
}


def pcb_parameters(version: str) -> dict[str, Any]:
    """Every parameter of PCB task ``version`` as JSON-able values (module docstring)."""
    env = PCBInsertionEnv(version=version)
    try:
        scene = env.spec_scene
        cfg = {f.name: getattr(env.cfg, f.name) for f in dataclasses.fields(env.cfg)}
        cfg["extra"] = dict(cfg["extra"])
        return {
            "version": version,
            "pcb": dataclasses.asdict(PCB_VERSIONS[version]["pcb"]),
            "scene": {
                "worldbody": scene.worldbody_xml,
                "held_part": scene.held_part_xml,
                "contact_xml": scene.contact_xml,
                "params": scene.params,
                "part_offset": [float(x) for x in scene.part_offset],
                "fixture_pos": [float(x) for x in scene.fixture_pos],
            },
            "option_xml": scene.option_xml(),
            "default_xml": scene.default_xml(),
            "contact": dataclasses.asdict(env.contact),
            "config": cfg,
            "pre_assembly_height": env.pre_assembly_height,
            "assembly_speed_limit": env.assembly_speed_limit,
            "approach_clearance": env.approach_clearance,
            "goal_randomisation": [env.goal_offset_range, env.goal_yaw_range_deg],
            "feature_groups": {k: list(v) for k, v in FEATURE_GROUPS.items()},
            "clearance_range": env.clearance_range,
            "teacher": dataclasses.asdict(TEACHER_STYLES[version]),
            "demonstration_seeds": DEMONSTRATION_SEEDS,
            # parameters a later version added: listed where a version has them, so the fingerprint of
            # an earlier version stays the one it was frozen with
            **{k: PCB_VERSIONS[version][k] for k in PCB_VERSION_KEYS_V2 if k in PCB_VERSIONS[version]},
        }
    finally:
        env.close()


def pcb_fingerprint(version: str) -> str:
    """SHA-256 of :func:`pcb_parameters` (canonical JSON, floats as ``repr``)."""
    text = json.dumps(pcb_parameters(version), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()
