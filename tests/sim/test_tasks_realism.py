"""Contact realism of the task geometry (robot-free carrier, stiff contacts): nominal insertion
succeeds, an offset beyond the clearance fails, a held tilt jams near the geometric limit."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_torch.sim.tasks.contact import DEFAULT_CONTACT, STIFF_CONTACT
from lfd_torch.sim.tasks.realism import geometric_jam_depth, push_peg
from lfd_torch.sim.tasks.scenes import PEG_STEEL_15

R = PEG_STEEL_15.radius
DEPTH = PEG_STEEL_15.depth


@pytest.mark.parametrize("clearance", [1e-4, 5e-4])
def test_nominal_insertion_reaches_the_floor(clearance):
    out = push_peg(clearance)
    assert out["unstable"] == 0.0
    assert out["depth"] == pytest.approx(DEPTH, abs=3e-4)


def test_lateral_error_inside_chamfer_is_corrected():
    # 0.1 mm lateral error (seed 003's start) with a 0.1 mm clearance: the chamfer guides the peg in
    out = push_peg(1e-4, offset=1e-4)
    assert out["depth"] > DEPTH - 1e-3


@pytest.mark.parametrize("clearance", [1e-4, 5e-4])
def test_offset_beyond_clearance_and_chamfer_fails(clearance):
    out = push_peg(clearance, offset=clearance / 2 + PEG_STEEL_15.chamfer + 5e-4)
    assert out["depth"] < 0.0  # stays on the rim


@pytest.mark.parametrize(("clearance", "tilt"), [(1e-4, 2.0), (1e-4, 3.0), (5e-4, 3.0), (2e-4, 1.0)])
def test_held_tilt_jams_near_the_geometric_limit(clearance, tilt):
    geo = geometric_jam_depth(R, clearance, tilt)
    out = push_peg(clearance, tilt_deg=tilt, k_ori=2000.0)
    assert out["unstable"] == 0.0
    # jams (does not reach the floor) at the rigid-body depth, plus < 1.2 mm of contact compliance
    assert geo - 2e-4 < out["depth"] < geo + 1.2e-3
    assert out["depth"] < DEPTH / 2


def test_stiff_contacts_are_closer_to_the_geometric_limit_than_mujoco_defaults():
    geo = geometric_jam_depth(R, 1e-4, 2.0)
    stiff = push_peg(1e-4, tilt_deg=2.0, k_ori=2000.0)["depth"]
    soft = push_peg(1e-4, tilt_deg=2.0, k_ori=2000.0, contact=DEFAULT_CONTACT)["depth"]
    assert abs(stiff - geo) < 0.6 * abs(soft - geo)
    # a zero-clearance peg: MuJoCo's soft defaults let it slide much deeper than the stiff contacts
    assert push_peg(0.0, contact=DEFAULT_CONTACT)["depth"] > push_peg(0.0)["depth"] + 5e-3


def test_geometric_limit_formula():
    # small-angle check: l ~ (c + d a^2 / 2) / a
    a = np.radians(1.0)
    assert geometric_jam_depth(R, 1e-4, 1.0) == pytest.approx(
        (1e-4 + 2 * R * a * a / 2) / a - R * a, rel=1e-3
    )
    assert geometric_jam_depth(R, 1e-4, 0.0) == float("inf")


def _press_cover(contact):
    from lfd_torch.sim.tasks import SnapFitEnv

    env = SnapFitEnv(contact=contact, action_mode="pose", policy_rate=20.0, max_episode_time=10.0)
    env.reset(seed=0, options={"initial_offset": (0.0, 0.0, 0.0)})
    travel, info = 0.0, {}
    for z in np.concatenate([np.linspace(0.016, -0.0025, 80), np.full(60, -0.0025)]):
        p, q = env.fixture_to_ee_pose(np.array([0.0, 0.0, z]))
        *_, term, trunc, info = env.step(np.concatenate([p, q, np.zeros(6), [1.0]]))
        travel = max(travel, float(env.latch_positions().max()))
        if term or trunc:
            break
    return env, info, travel


def test_latches_deflect_fully_with_stiff_contacts_not_with_defaults():
    from lfd_torch.sim.tasks import SnapFitSpec

    spec = SnapFitSpec()
    need = spec.latch_overlap + spec.clearance / 2  # tooth protrusion the cover edge must push away
    env, info, travel = _press_cover(STIFF_CONTACT)
    assert info["success"] and travel > 0.9 * need
    env_d, info_d, travel_d = _press_cover(DEFAULT_CONTACT)
    # MuJoCo's soft defaults let the light latch be partly pushed through: less travel, lower snap force
    assert travel_d < travel - 1e-4
    assert info_d["max_force"] < 0.5 * info["max_force"]
