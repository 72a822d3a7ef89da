"""The controller's per-command path (cached factorisations, per-plan constants, numpy float64) equals
the uncached torch computation on recorded queries: the demonstrations' own measured poses and
wrenches replayed as observations through the two-phase policy, command by command. Tracker indices,
targets, gains and band decisions are equal; the wrench GMR and the band ratios, computed in numpy
(``WrenchModel.predict_point_np``, :func:`~lfd_torch.policies.wrench.wrench_band_np`), agree with the
validated torch ``WrenchModel.predict`` / :func:`~lfd_torch.policies.wrench.wrench_band` to 1e-12
relative (the documented tolerance of the numpy path; the golden episode records are unchanged)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lfd_torch.data import DemonstrationSet
from lfd_torch.eval.method import Observation
from lfd_torch.impedance import seed000_gains
from lfd_torch.policies import EpisodeFrames, ImpedanceObservation, TwoPhasePolicy
from lfd_torch.policies.adapters import command_to_action, impedance_observation
from lfd_torch.policies.wrench import wrench_band, wrench_band_np

#: the numpy command path against the torch computation (relative to the largest entry)
REL = 1e-12


def _rel(a: torch.Tensor | np.ndarray, b: torch.Tensor) -> float:
    a = torch.as_tensor(a)
    return float((a - b).abs().max() / b.abs().max().clamp_min(1e-300))


@given(
    v=arrays(np.float64, 3, elements=st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False)),
    q=arrays(np.float64, 4, elements=st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False)),
    log_scale=st.integers(-9, 2),
)
def test_numpy_sqrt_dot_is_the_norm_the_uncached_path_took(
    v: np.ndarray, q: np.ndarray, log_scale: int
) -> None:
    """The tracker and the contact check measure 3-vectors as ``sqrt(dot(e, e))`` in numpy where the
    uncached path took ``torch.linalg.vector_norm``; the action's quaternion is normalised by
    ``sqrt(dot(q, q))`` where it took ``np.linalg.norm``. The thresholds see the same numbers."""
    x = v * 10.0**log_scale
    assert math.sqrt(float(np.dot(x, x))) == float(torch.from_numpy(x).norm())
    assert math.sqrt(float(np.dot(q, q))) == float(np.linalg.norm(q))


def _reference_index(
    points: torch.Tensor, state: dict, time: float, p: torch.Tensor, thr: float, tmo: float
) -> int:
    """The point tracker with torch norms (the uncached rule of seed 000 sec. 3.2)."""
    if state["since"] is None:
        state["since"] = time
    if state["done"]:
        return state["index"]
    while True:
        err = float((points[state["index"]] - p).norm())
        reached, timed_out = err < thr, (time - state["since"]) >= tmo
        if not (reached or timed_out):
            break
        if state["index"] == points.shape[0] - 1:
            state["done"] = True
            break
        state["index"] += 1
        state["since"] = time
        if not reached:
            break
    return state["index"]


def test_cached_command_path_equals_uncached_on_recorded_queries(
    two_phase: TwoPhasePolicy, pcb_demos: DemonstrationSet
) -> None:
    pol = two_phase
    band = pol.band
    n_band = n_queries = n_outside = 0
    for d in (pcb_demos[0], pcb_demos[4]):
        assert d.initial_pose is not None and d.goal_pose is not None and d.wrench is not None
        assert d.phase is not None
        plan = pol.plan(EpisodeFrames(d.initial_pose, d.goal_pose))
        i_ass = int(torch.nonzero(plan.phase == 1)[0])
        t0 = float(d.timestamps[0])
        # the whole demonstration from the plan's start, then its assembling phase from the plan's
        # first assembling point (the band's queries at the demonstration's contact wrenches)
        for first_point, samples in ((0, range(d.num_steps)), (i_ass, torch.nonzero(d.phase == 1)[:, 0])):
            pol.start(plan)
            pol.tracker.index = first_point
            state = {"index": first_point, "since": None, "done": False}
            for n in [int(k) for k in samples][::2]:
                t = float(d.timestamps[n]) - t0
                p = d.ee_position[n].to(torch.float64)
                w = d.wrench[n].to(torch.float64)
                cmd = pol.command(ImpedanceObservation(t, p, d.ee_quaternion[n].to(torch.float64), w))
                if cmd.stop_reason is not None:
                    break
                i = _reference_index(
                    plan.positions, state, t, p, pol.tracking.threshold, pol.tracking.timeout_s
                )
                assert cmd.waypoint == i and cmd.done == state["done"]
                assert torch.equal(cmd.position, plan.positions[i].to(torch.float64))
                assert torch.equal(cmd.quaternion, plan.quaternions[i].to(torch.float64))
                assert cmd.gains == seed000_gains(cmd.k_pos, pol.tracking.d_pos)
                # the uncached wrench GMR: validated GMM.predict with per-query factorisations
                goal = plan.extras["goal_pose"]
                w_hat, w_cov = pol.wrench_model.predict(p.reshape(1, 3), goal, band.covariance)
                terms = pol.wrench_model.goal_terms(goal)
                cached, cached_cov = pol.wrench_model.predict_point(p, terms, band.covariance)
                assert torch.equal(cached, w_hat) and torch.equal(cached_cov, w_cov)  # torch: bit for bit
                terms_np = pol.wrench_model.goal_terms_np(goal)
                m_np, c_np = pol.wrench_model.predict_point_np(p.numpy(), terms_np, band.covariance)
                assert _rel(m_np, w_hat[0]) <= REL and _rel(c_np, w_cov[0]) <= REL
                n_queries += 1
                if cmd.info["band_active"]:
                    n_band += 1
                    assert _rel(cmd.wrench_ff, band.ff_scale * w_hat[0]) <= REL
                    chk = wrench_band(w, w_hat[0], w_cov[0], band.beta, band.force_noise, band.torque_noise)
                    # absolute near the threshold (1): where the floor dominates, the ratios are tiny
                    # and their eigenbasis is near-degenerate
                    ratio = float(chk.max_ratio)
                    assert abs(cmd.info["band_ratio"] - ratio) <= REL * max(1.0, ratio)
                    assert (cmd.info["band_ratio"] <= 1.0) == bool(chk.inside)  # the same decision
                    n_outside += not bool(chk.inside)
                else:
                    assert not bool(cmd.wrench_ff.any())
    assert n_band > 20 and n_queries > 200  # the replays reached the assembling phase


def test_wrench_band_np_agrees_with_the_torch_band() -> None:
    """Random floored covariances (eigenvalues well apart, so the eigenbases are determined), both
    block forms, leading dimensions and single queries: the same ratios to 1e-12 and the same
    decisions; arguments are checked by name as in :func:`wrench_band`."""
    g = np.random.default_rng(5)
    a = g.normal(size=(4, 3, 6, 6))
    s = np.sqrt(np.array([5.0] * 3 + [0.05] * 3))
    cov = s[:, None] * (a @ np.swapaxes(a, -1, -2)) * s  # symmetric positive definite, N and N m scales
    predicted = g.normal(size=(4, 3, 6))
    measured = predicted + g.normal(size=(4, 3, 6)) * s * 2.0
    for blocks in ("force_torque", "full"):
        ref = wrench_band(
            torch.from_numpy(measured),
            torch.from_numpy(predicted),
            torch.from_numpy(cov),
            2.5,
            1.0,
            0.1,
            blocks,
        )
        got = wrench_band_np(measured, predicted, cov, 2.5, 1.0, 0.1, blocks)
        assert got.ratio.shape == (4, 3, 6) and got.inside.shape == (4, 3)
        assert _rel(got.ratio, ref.ratio) <= REL and _rel(got.eigenvalues, ref.eigenvalues) <= REL
        assert np.array_equal(got.inside, ref.inside.numpy())
        assert _rel(got.max_ratio, ref.max_ratio) <= REL
        for idx in ((0, 0), (1, 2), (3, 1)):  # one query at a time (the controller's; LAPACK directly)
            one = wrench_band_np(measured[idx], predicted[idx], cov[idx], 2.5, 1.0, 0.1, blocks)
            assert one.ratio.shape == (6,) and bool(one.inside) == bool(ref.inside[idx])
            assert _rel(one.ratio, ref.ratio[idx]) <= REL
            assert _rel(one.eigenvalues, ref.eigenvalues[idx]) <= REL
    assert 0 < int(got.inside.sum()) < got.inside.size  # both decisions occur
    with pytest.raises(ValueError, match="blocks"):
        wrench_band_np(measured, predicted, cov, blocks="diag")
    with pytest.raises(ValueError, match="beta"):
        wrench_band_np(measured, predicted, cov, beta=0.0)
    with pytest.raises(ValueError, match="noise floors"):
        wrench_band_np(measured, predicted, cov, force_noise=-1.0)


@pytest.mark.parametrize(("orientation_mode", "query_period_s"), [("plan", 0.0), ("online", 0.02)])
def test_act_on_env_observations_equals_command_through_tensors(
    two_phase: TwoPhasePolicy, pcb_demos: DemonstrationSet, orientation_mode: str, query_period_s: float
) -> None:
    """``act`` feeds the env observation's arrays straight into the numpy command path and assembles
    the action from per-plan rows; the same observations through :meth:`command` (tensors,
    ``impedance_observation``) and ``command_to_action`` give the same actions bit for bit, through
    the band's queries and a band stop, with the plan's or the online orientation and with a
    re-query period (the cached wrench)."""
    pol = two_phase
    d = pcb_demos[4]
    assert d.initial_pose is not None and d.goal_pose is not None and d.wrench is not None
    plan = pol.plan(EpisodeFrames(d.initial_pose, d.goal_pose))
    i_ass = int(torch.nonzero(plan.phase == 1)[0])
    t0 = float(d.timestamps[0])
    samples = [int(k) for k in torch.nonzero(d.phase == 1)[:, 0]][::2]  # the assembling phase
    obs = []
    for j, n in enumerate(samples):
        vec = np.concatenate([d.ee_position[n].numpy(), d.ee_quaternion[n].numpy(), np.zeros(26)])
        w = d.wrench[n].numpy().astype(np.float64)
        if j > 0.6 * len(samples):
            w = w + np.array([0.0, 0.0, 80.0, 0.0, 0.0, 0.0])  # leaves the band: a stop
        obs.append(Observation(vec, {"wrench_mean": w}, j, float(d.timestamps[n]) - t0))
    saved = pol.orientation_mode, pol.band
    pol.orientation_mode = orientation_mode
    pol.band = dataclasses.replace(pol.band, query_period_s=query_period_s)
    try:
        pol._plan_error = None
        pol.start(plan)
        pol.tracker.index = i_ass  # from the plan's first assembling point, as above
        direct = [pol.act(o) for o in obs]
        stops = [pol.stop_reason]
        pol.start(plan)
        pol.tracker.index = i_ass
        via = [command_to_action(pol.command(impedance_observation(o))) for o in obs]
    finally:
        pol.orientation_mode, pol.band = saved
    assert all(np.array_equal(a, b) for a, b in zip(direct, via, strict=True))
    assert stops == ["wrench_band"]
    assert any(a[7:13].any() for a in direct)  # feed-forward commands were among them
