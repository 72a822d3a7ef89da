"""The controller's per-command path (cached factorisations, per-plan constants) equals the uncached
computation on recorded queries: the demonstrations' own measured poses and wrenches replayed as
observations through the two-phase policy, command by command."""

from __future__ import annotations

import math

import numpy as np
import torch
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lfd_torch.data import DemonstrationSet
from lfd_torch.impedance import seed000_gains
from lfd_torch.policies import EpisodeFrames, ImpedanceObservation, TwoPhasePolicy
from lfd_torch.policies.wrench import wrench_band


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
    n_band = n_queries = 0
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
                cached, cached_cov = pol.wrench_model.predict_point(p, pol._goal_terms, band.covariance)
                assert float((cached - w_hat).abs().max()) <= 1e-12
                assert float((cached_cov - w_cov).abs().max()) <= 1e-12
                assert torch.equal(cached, w_hat) and torch.equal(cached_cov, w_cov)  # in fact bit for bit
                n_queries += 1
                if cmd.info["band_active"]:
                    n_band += 1
                    assert float((cmd.wrench_ff - band.ff_scale * w_hat[0]).abs().max()) <= 1e-12
                    chk = wrench_band(w, w_hat[0], w_cov[0], band.beta, band.force_noise, band.torque_noise)
                    assert abs(cmd.info["band_ratio"] - float(chk.max_ratio)) <= 1e-12
                else:
                    assert not bool(cmd.wrench_ff.any())
    assert n_band > 20 and n_queries > 200  # the replays reached the assembling phase
