"""Plans for retrieval frames stay close to the demos; novel frames move the plan with them."""

from __future__ import annotations

import math

import pytest
import torch

from lfd_torch.data import DemonstrationSet, Pose, synthetic_set
from lfd_torch.geometry import quat_angle, quat_mul, rotvec_to_quat
from lfd_torch.policies import EpisodeFrames, SingleTPGMMPolicy, TwoPhasePolicy, make_policy


def _frames(d) -> EpisodeFrames:  # type: ignore[no-untyped-def]
    return EpisodeFrames(d.initial_pose, d.goal_pose)


@pytest.mark.parametrize(("which", "start_tol"), [("two_phase", 0.01), ("tpgmm_k8", 0.02)])
def test_retrieval_close_to_demos(
    which: str, start_tol: float, request: pytest.FixtureRequest, pcb_demos: DemonstrationSet
) -> None:
    pol = request.getfixturevalue(which)
    for d in pcb_demos:
        plan = pol.plan(_frames(d))
        assert plan.positions.dtype == torch.float64 and plan.phase.dtype == torch.int64
        start_err = float((plan.positions[0] - d.initial_pose.position.double()).norm())
        end_err = float((plan.positions[-1] - d.goal_pose.position.double()).norm())
        assert start_err < start_tol, start_err  # K = 8 starts off its frame (seed 000 sec. 3.3)
        assert end_err < 0.003, end_err
        demo_len = float(d.ee_position.diff(dim=0).norm(dim=-1).sum())
        assert 0.7 * demo_len < plan.path_length < 1.3 * demo_len
        # the plan stays in the demonstrated envelope: near some demonstrated point everywhere
        pts = torch.cat([x.ee_position.double() for x in pcb_demos])
        dist = torch.cdist(plan.positions, pts).amin(-1)
        assert float(dist.max()) < 0.03 and float(dist.mean()) < 0.006
        assert float(quat_angle(plan.quaternions[-1], d.goal_pose.quaternion.double())) < math.radians(2.0)


def test_two_phase_ends_tighter_than_k8(
    two_phase: TwoPhasePolicy, tpgmm_k8: SingleTPGMMPolicy, pcb_demos: DemonstrationSet
) -> None:
    """For every retrieval frame the two-phase plan ends closer to the goal than the K = 8 baseline's."""
    for d in pcb_demos:
        goal = d.goal_pose.position.double()
        e2 = float((two_phase.plan(_frames(d)).positions[-1] - goal).norm())
        e8 = float((tpgmm_k8.plan(_frames(d)).positions[-1] - goal).norm())
        assert e2 < 1e-3, e2
        assert e2 < e8, (e2, e8)


def test_novel_goal_moves_the_assembly_with_it(
    two_phase: TwoPhasePolicy, pcb_demos: DemonstrationSet
) -> None:
    d = pcb_demos[0]
    goal = d.goal_pose
    yaw = rotvec_to_quat(torch.tensor([0.0, 0.0, math.radians(10.0)], dtype=torch.float64))
    new_goal = Pose(
        goal.position.double() + torch.tensor([0.015, -0.01, 0.0], dtype=torch.float64),
        quat_mul(yaw, goal.quaternion.double()),
    )
    plan = two_phase.plan(EpisodeFrames(d.initial_pose, new_goal))
    assert float((plan.positions[-1] - new_goal.position).norm()) < 2e-3
    pre = plan.extras["pre_assembly_pose"]
    # the pre-assembly pose keeps its goal-relative offset
    rel_old = two_phase.pre_assembly.compose(goal)
    assert (
        float((goal.to_local(rel_old.position.float()).double() - new_goal.to_local(pre.position)).norm())
        < 1e-5
    )
    # the assembling part, seen from the goal, hardly changes
    plan0 = two_phase.plan(_frames(d))
    n = 30
    a = goal.to_local(plan0.positions[-n:].float()).double()
    b = new_goal.to_local(plan.positions[-n:])
    assert float((a - b).norm(dim=-1).max()) < 2e-3
    assert float(quat_angle(plan.quaternions[-1], new_goal.quaternion)) < math.radians(2.0)


def test_auto_segmentation_path_fits(pcb_demos: DemonstrationSet) -> None:
    pol = make_policy(
        "two_phase",
        segmentation={"source": "auto"},
        approach={"k": 6},
        assembly={"k": 4},
        orientation={"k": 3},
        wrench={"k": 3},
    )
    pol.fit(pcb_demos)
    assert isinstance(pol, TwoPhasePolicy) and pol.fit_info["phase_source"] == "auto"
    assert pol.fit_info["k_approach"] == 6 and pol.fit_info["k_assembly"] == 4
    plan = pol.plan(_frames(pcb_demos[3]))
    assert float((plan.positions[-1] - pcb_demos[3].goal_pose.position.double()).norm()) < 0.003


def test_synthetic_set_without_sim() -> None:
    ds = synthetic_set(5, num_steps=(150, 200), seed=3, dtype=torch.float64)
    for name in ("two_phase", "tpgmm_k8"):
        pol = make_policy(
            name, **({"approach": {"k": 4}, "assembly": {"k": 3}} if name == "two_phase" else {})
        )
        pol.fit(ds)
        plan = pol.plan(_frames(ds[0]))
        assert torch.isfinite(plan.positions).all() and torch.isfinite(plan.quaternions).all()
        assert float((plan.positions[-1] - ds[0].goal_pose.position.double()).norm()) < 0.01


def test_heldout_k_selection_in_the_policies() -> None:
    """``criterion="heldout"`` reaches every selected mixture; fit_info and results report it."""
    ds = synthetic_set(4, num_steps=(150, 200), seed=3, dtype=torch.float64)
    sel = {"ks": [1, 2, 3, 4], "criterion": "heldout"}
    pol = make_policy("two_phase", approach=sel, assembly=sel, orientation={"k": 2}, wrench={"k": 2})
    pol.fit(ds)
    info = pol.fit_info
    for key in ("approach", "assembly"):
        assert info[f"criterion_{key}"] == "heldout" and set(info[f"heldout_{key}"]) == {1, 2, 3, 4}
        scores = info[f"heldout_{key}"]
        assert info[f"k_{key}"] == max(scores, key=scores.get)
    assert pol.run_extensions()["fit_info"]["k_approach"] == info["k_approach"]
    base = make_policy("tpgmm_bic", ks=[1, 2, 3], criterion="heldout", orientation={"k": 2}, wrench={"k": 2})
    base.fit(ds)
    assert base.fit_info["criterion"] == "heldout" and base.fit_info["k"] in (1, 2, 3)
    wrench = make_policy("tpgmm_k8", orientation={"k": 2}, wrench={"ks": [1, 2], "criterion": "heldout"})
    assert wrench.fit(ds).fit_info["k_wrench"] in (1, 2)
    with pytest.raises(ValueError, match="criterion must be one of"):
        make_policy("two_phase", approach={"criterion": "cv"})


def test_missing_labels_are_a_clear_error(pcb_demos: DemonstrationSet) -> None:
    ds = DemonstrationSet([d.replace(phase=None, phase_names=None) for d in pcb_demos], fps=pcb_demos.fps)
    with pytest.raises(ValueError, match="segmentation.source='auto'"):
        make_policy("two_phase").fit(ds)


def test_baseline_wrench_data_options() -> None:
    ds = synthetic_set(4, num_steps=(150, 180), seed=4, dtype=torch.float64)
    whole = make_policy("tpgmm_k8", wrench_data="whole").fit(ds)
    assert whole.wrench_model is not None  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="wrench_data"):
        make_policy("tpgmm_k8", wrench_data="approach").fit(ds)
    unlabeled = DemonstrationSet([d.replace(phase=None, phase_names=None) for d in ds], fps=ds.fps)
    with pytest.raises(ValueError, match="phase labels"):
        make_policy("tpgmm_k8").fit(unlabeled)
    make_policy("tpgmm_k8", segmentation={"source": "auto"}).fit(unlabeled)
