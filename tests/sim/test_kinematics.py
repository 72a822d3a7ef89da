"""pytorch-kinematics chain of the Panda vs MuJoCo: FK, Jacobian (<= 1e-6, 1000 configurations), grads, IK."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from lfd_torch.geometry import rotation_error
from lfd_torch.sim.kinematics import PandaKinematics
from lfd_torch.sim.robot import JOINT_LOWER, JOINT_UPPER, PandaHandles, build_scene_xml

# a non-trivial base placement so that world-frame parity is really tested
XML = build_scene_xml(
    '<geom name="floor" type="plane" size="2 2 0.1"/>',
    '<geom name="peg" type="cylinder" size="0.01 0.03" pos="0 0 0.03" density="7800"/>',
    base_pos=(0.1, -0.2, 0.05),
    base_quat=(0.9238795325, 0.0, 0.0, 0.3826834324),
)


@pytest.fixture(scope="module")
def kin() -> PandaKinematics:
    return PandaKinematics(XML)


def test_fk_and_jacobian_match_mujoco_on_1000_configs(kin: PandaKinematics) -> None:
    m = mujoco.MjModel.from_xml_string(XML)
    d = mujoco.MjData(m)
    h = PandaHandles.from_model(m)
    rng = np.random.default_rng(0)
    qs = rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(1000, 7))
    qt = torch.as_tensor(qs)
    pos, quat = kin.forward(qt)  # one batched call each
    jac_t = kin.jacobian(qt)
    assert pos.shape == (1000, 3) and quat.shape == (1000, 4) and jac_t.shape == (1000, 6, 7)
    assert pos.dtype == torch.float64
    mj_pos = np.zeros((1000, 3))
    mj_rot = np.zeros((1000, 3, 3))
    mj_jac = np.zeros((1000, 6, 7))
    jac = np.zeros((6, m.nv))
    for i, q in enumerate(qs):
        d.qpos[h.qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jac[:3], jac[3:], h.ee_site_id)
        mj_pos[i] = d.site_xpos[h.ee_site_id]
        mj_rot[i] = d.site_xmat[h.ee_site_id].reshape(3, 3)
        mj_jac[i] = jac[:, h.dof_adr]
    rot = kin.forward_matrix(qt)[:, :3, :3].numpy()
    assert np.abs(pos.numpy() - mj_pos).max() <= 1e-6
    assert np.abs(rot - mj_rot).max() <= 1e-6
    assert np.abs(jac_t.numpy() - mj_jac).max() <= 1e-6


def test_fk_is_differentiable_and_gradient_is_the_jacobian(kin: PandaKinematics) -> None:
    q = torch.tensor([0.1, -0.5, 0.2, -2.0, 0.3, 1.6, 0.7], dtype=torch.float64, requires_grad=True)
    jac_auto = torch.autograd.functional.jacobian(lambda x: kin.forward(x)[0], q)
    assert torch.allclose(jac_auto, kin.jacobian(q.detach())[:3], atol=1e-9)
    pos, _ = kin.forward(q)
    pos.sum().backward()
    assert q.grad is not None and torch.isfinite(q.grad).all()


def test_batched_ik_reaches_poses_near_home(kin: PandaKinematics) -> None:
    rng = np.random.default_rng(1)
    q_true = torch.as_tensor(kin.q_home.numpy() + rng.uniform(-0.3, 0.3, size=(32, 7)))
    q_true = torch.minimum(torch.maximum(q_true, kin.lower), kin.upper)
    pos, quat = kin.forward(q_true)
    q, ok, pe, re = kin.inverse_kinematics(pos, quat)
    assert ok.all(), (pe.max(), re.max())
    p2, q2 = kin.forward(q)
    assert (p2 - pos).norm(dim=-1).max() < 1e-5
    assert rotation_error(quat, q2).norm(dim=-1).max() < 1e-4


def test_bad_inputs(kin: PandaKinematics) -> None:
    with pytest.raises(ValueError):
        kin.forward(torch.zeros(3, 6))
    with pytest.raises(ValueError):
        kin.inverse_kinematics(torch.zeros(3), torch.zeros(4))
    with pytest.raises(ValueError):
        PandaKinematics(XML, end_frame="no_such_frame")
