"""Compiled (numba) arithmetic of the 1 kHz loop: the control laws' linear algebra and the task
monitor's per-step checks, each one call per physics step.

Why compiled: at 1 kHz every numpy call on a 6- or 7-vector costs 0.3-1.5 us of interpreter and
dispatch overhead for nanoseconds of arithmetic; the Cartesian impedance law took ~20 of them per
step (13-20 us) against a 5-7 us ``mj_step`` in free space. One ``numba.njit`` call costs ~1.5 us.
MuJoCo still does everything it has a function for (``mj_jacSite``, ``mju_mat2Quat``,
``mju_subQuat``, ``mju_rotVecQuat``, the physics); these kernels only do the products, the
damped null-space solve, clipping, the F/T conversion and the monitor's reductions. They compute the
same expressions as the numpy code they replace (torque parity to 1e-10 N m per step:
``tests/sim/test_torque_parity.py``); only the order of floating-point sums may differ.

Kernels are compiled on first use and cached on disk (``cache=True``, next to this file or in
``NUMBA_CACHE_DIR``); float64 only, no fast-math.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "impedance_torque",
    "joint_torque",
    "abs_max",
    "ft_wrench",
    "filter_wrench",
    "decay_filter",
    "classify_contacts",
    "in_fixture_zone",
    "contact_checks",
    "ZONE_SIZE",
    "admittance_update",
]

_jit = numba.njit(cache=True, nogil=True, fastmath=False, boundscheck=False)


#: layout of :func:`impedance_torque`'s parameter vector ``p``: ``[K, -D]`` (6 x 12, row-major), the
#: posture stiffness and damping (7 each), the torque limits (7), ``lambda^2``
P_KD, P_KN, P_DN, P_TMAX, P_LAM2, P_SIZE = 0, 72, 79, 86, 93, 94
#: layout of its work vector ``w``: ``x = [e_p; e_o; v; w]`` (12), the body-frame rotation error ``r``
#: (3, filled by the caller), the torques (7), scratch (64)
W_X, W_RB, W_TAU, W_SCRATCH, W_SIZE = 0, 12, 15, 22, 86


@_jit
def impedance_torque(
    jac: np.ndarray,
    pos_d: np.ndarray,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    bias: np.ndarray,
    wrench_ff: np.ndarray,
    q_null: np.ndarray,
    p: np.ndarray,
    flags: int,
    w: np.ndarray,
) -> None:
    """Seed 000 eq. 10 with the exact damped null-space posture term; torques into ``w[W_TAU:]`` (7).

    Fills ``x`` with ``[e_p; e_o; v; w]``: ``e_p = pos_d - site_xpos``, ``e_o = R r`` (the caller's
    ``mju_subQuat`` rotation ``r`` in the site frame, rotated into world axes by the site's ``R`` =
    ``site_xmat`` (9,) row-major; halved with flag 16) and the twist ``J qvel``. Then
    ``tau = J^T (KD x - w_ff - y) + t0 (+ bias)``, clipped, with ``t0 = k_n (q_n - q) - d_n qd`` and
    ``y = (J J^T + lambda^2 I)^-1 J t0`` (so that ``J^T y`` removes ``t0``'s task-space part:
    ``N t0 = t0 - J^T y``). ``flags``: 1 feed-forward, 2 null-space term, 4 gravity compensation,
    8 clip, 16 half-angle ``e_o``. Few arguments on purpose: each costs ~0.1 us to pass.
    """
    nr, nc = 6, 7
    x = w[W_X : W_X + 12]
    rb = w[W_RB : W_RB + 3]
    tau = w[W_TAU : W_TAU + 7]
    a = w[W_SCRATCH : W_SCRATCH + 36]
    t0 = w[W_SCRATCH + 36 : W_SCRATCH + 43]
    jt = w[W_SCRATCH + 43 : W_SCRATCH + 49]
    wr = w[W_SCRATCH + 49 : W_SCRATCH + 55]
    y = w[W_SCRATCH + 55 : W_SCRATCH + 61]
    scale = 0.5 if flags & 16 else 1.0
    for i in range(3):
        x[i] = pos_d[i] - site_xpos[i]
        r = site_xmat[3 * i] * rb[0] + site_xmat[3 * i + 1] * rb[1]
        x[3 + i] = scale * (r + site_xmat[3 * i + 2] * rb[2])
    for i in range(nr):
        s = 0.0
        for j in range(nc):
            s += jac[i, j] * qvel[j]
        x[6 + i] = s
    for i in range(nr):
        s = 0.0
        for j in range(12):
            s += p[P_KD + 12 * i + j] * x[j]
        wr[i] = s
    if flags & 1:
        for i in range(nr):
            wr[i] -= wrench_ff[i]
    if flags & 2:
        for j in range(nc):
            t0[j] = p[P_KN + j] * (q_null[j] - qpos[j]) - p[P_DN + j] * qvel[j]
        for i in range(nr):
            s = 0.0
            for k in range(nc):
                s += jac[i, k] * t0[k]
            jt[i] = s
            for j in range(i + 1):
                s = 0.0
                for k in range(nc):
                    s += jac[i, k] * jac[j, k]
                a[i * nr + j] = s
        for i in range(nr):
            a[i * nr + i] += p[P_LAM2]
        # Cholesky A = L L^T (lower triangle in place), then L L^T y = J t0
        for j in range(nr):
            s = a[j * nr + j]
            for k in range(j):
                s -= a[j * nr + k] * a[j * nr + k]
            ljj = math.sqrt(s)
            a[j * nr + j] = ljj
            for i in range(j + 1, nr):
                s = a[i * nr + j]
                for k in range(j):
                    s -= a[i * nr + k] * a[j * nr + k]
                a[i * nr + j] = s / ljj
        for i in range(nr):
            s = jt[i]
            for k in range(i):
                s -= a[i * nr + k] * y[k]
            y[i] = s / a[i * nr + i]
        for i in range(nr - 1, -1, -1):
            s = y[i]
            for k in range(i + 1, nr):
                s -= a[k * nr + i] * y[k]
            y[i] = s / a[i * nr + i]
        for i in range(nr):
            wr[i] -= y[i]
    for j in range(nc):
        s = 0.0
        for i in range(nr):
            s += jac[i, j] * wr[i]
        if flags & 2:
            s += t0[j]
        if flags & 4:
            s += bias[j]
        if flags & 8:
            tmax = p[P_TMAX + j]
            if s > tmax:
                s = tmax
            elif s < -tmax:
                s = -tmax
        tau[j] = s


@_jit
def joint_torque(
    q_d: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    bias: np.ndarray,
    stiffness: np.ndarray,
    damping: np.ndarray,
    flags: int,
    tau_max: np.ndarray,
    tau: np.ndarray,
) -> None:
    """Joint impedance ``K_j (q_d - q) - D_j qd (+ bias)``, clipped, into ``tau`` (7,); ``flags``
    as :func:`impedance_torque` (4 gravity compensation, 8 clip)."""
    for j in range(7):
        s = stiffness[j] * (q_d[j] - qpos[j]) - damping[j] * qvel[j]
        if flags & 4:
            s += bias[j]
        if flags & 8:
            if s > tau_max[j]:
                s = tau_max[j]
            elif s < -tau_max[j]:
                s = -tau_max[j]
        tau[j] = s


@_jit
def abs_max(v: np.ndarray) -> float:
    """``max |v_i|`` (NaN if any entry is NaN; 0 for an empty vector)."""
    m = 0.0
    for i in range(v.shape[0]):
        a = abs(v[i])
        if a != a:
            return a
        if a > m:
            m = a
    return m


@_jit
def ft_wrench(
    force: np.ndarray,
    torque: np.ndarray,
    ft_xmat: np.ndarray,
    ft_xpos: np.ndarray,
    ee_xpos: np.ndarray,
    com: np.ndarray,
    weight: np.ndarray,
    out: np.ndarray,
) -> None:
    """The F/T reading in the project convention (:func:`lfd_torch.sim.robot.wrench.contact_wrench`).

    ``f = -R F - m g``, ``m_site = -R M - (c - p_site) x (m g)``, ``m_ee = m_site + (p_site - p_ee) x f``
    with ``R`` the sensor site's rotation (``ft_xmat``, (9,) row-major) and ``weight = m g`` (3,).
    """
    for i in range(3):
        f = 0.0
        t = 0.0
        for k in range(3):
            f += ft_xmat[3 * i + k] * force[k]
            t += ft_xmat[3 * i + k] * torque[k]
        out[i] = -f - weight[i]
        out[3 + i] = -t
    a0, a1, a2 = com[0] - ft_xpos[0], com[1] - ft_xpos[1], com[2] - ft_xpos[2]
    out[3] -= a1 * weight[2] - a2 * weight[1]
    out[4] -= a2 * weight[0] - a0 * weight[2]
    out[5] -= a0 * weight[1] - a1 * weight[0]
    b0, b1, b2 = ft_xpos[0] - ee_xpos[0], ft_xpos[1] - ee_xpos[1], ft_xpos[2] - ee_xpos[2]
    out[3] += b1 * out[2] - b2 * out[1]
    out[4] += b2 * out[0] - b0 * out[2]
    out[5] += b0 * out[1] - b1 * out[0]


@_jit
def filter_wrench(w: np.ndarray, wf: np.ndarray, wsum: np.ndarray, alpha: float, stats: np.ndarray) -> bool:
    """One step of the monitor's force filter: ``wf += alpha (w - wf)``, ``wsum += w``.

    :returns: False (and leaves ``wf`` / ``wsum`` alone) when ``w`` is not finite; else True with
        ``stats[0] = |wf[:3]|``, ``stats[1] = |wf[3:]|``.
    """
    for i in range(6):
        if not math.isfinite(w[i]):
            return False
    for i in range(6):
        wf[i] += alpha * (w[i] - wf[i])
        wsum[i] += w[i]
    stats[0] = math.sqrt(wf[0] * wf[0] + wf[1] * wf[1] + wf[2] * wf[2])
    stats[1] = math.sqrt(wf[3] * wf[3] + wf[4] * wf[4] + wf[5] * wf[5])
    return True


@_jit
def decay_filter(wf: np.ndarray, alpha: float) -> bool:
    """Contact-free step of the force filter: ``wf *= 1 - alpha``; zeroes it and returns False once
    ``max |wf| < 1e-6`` (the filter is then inactive), else True."""
    m = 0.0
    for i in range(6):
        wf[i] *= 1.0 - alpha
        a = abs(wf[i])
        if a > m:
            m = a
    if m < 1e-6:
        for i in range(6):
            wf[i] = 0.0
        return False
    return True


@_jit
def classify_contacts(geom: np.ndarray, pair_code: np.ndarray, out: np.ndarray) -> int:
    """Per contact ``i`` (geom pairs (ncon, 2)), ``out[i] = pair_code[g1, g2]`` (0 expected, 1
    unexpected, 2 part on a target feature: unexpected outside the assembly zone).

    :returns: bit 1 set if any contact is unexpected, bit 2 if any touches a target feature.
    """
    flags = 0
    for i in range(geom.shape[0]):
        c = pair_code[geom[i, 0], geom[i, 1]]
        out[i] = c
        if c == 1:
            flags |= 1
        elif c == 2:
            flags |= 2
    return flags


#: layout of a fixture-zone vector (:class:`lfd_torch.sim.tasks.monitor.FixtureZone`): lower bounds
#: (3), upper bounds (3), radius of the cylinder about the fixture z axis (inf: none)
ZONE_LO, ZONE_HI, ZONE_RADIUS, ZONE_SIZE = 0, 3, 6, 7


@_jit
def in_fixture_zone(zone: np.ndarray, part_xpos: np.ndarray, frame: np.ndarray) -> bool:
    """Whether the part site is in the assembly zone: ``p = R^T (x - c)`` (``frame`` = ``[c (3),
    R (9) row-major]``, world from fixture), ``lo < p < hi`` per axis and ``hypot(p_x, p_y) <
    radius`` (NaN: outside)."""
    d0 = part_xpos[0] - frame[0]
    d1 = part_xpos[1] - frame[1]
    d2 = part_xpos[2] - frame[2]
    p0 = frame[3] * d0 + frame[6] * d1 + frame[9] * d2
    p1 = frame[4] * d0 + frame[7] * d1 + frame[10] * d2
    p2 = frame[5] * d0 + frame[8] * d1 + frame[11] * d2
    if not (zone[ZONE_LO] < p0 < zone[ZONE_HI]):
        return False
    if not (zone[ZONE_LO + 1] < p1 < zone[ZONE_HI + 1]):
        return False
    if not (zone[ZONE_LO + 2] < p2 < zone[ZONE_HI + 2]):
        return False
    r = zone[ZONE_RADIUS]
    if r < math.inf and not math.hypot(p0, p1) < r:
        return False
    return True


@_jit
def contact_checks(
    force: np.ndarray,
    torque: np.ndarray,
    ft_xmat: np.ndarray,
    ft_xpos: np.ndarray,
    ee_xpos: np.ndarray,
    com: np.ndarray,
    weight: np.ndarray,
    w: np.ndarray,
    wf: np.ndarray,
    wsum: np.ndarray,
    alpha: float,
    stats: np.ndarray,
    geom: np.ndarray,
    pair_code: np.ndarray,
    codes: np.ndarray,
    zone: np.ndarray,
    part_xpos: np.ndarray,
    frame: np.ndarray,
) -> int:
    """The task monitor's checks of one physics step with contacts, in one call: the F/T wrench
    (:func:`ft_wrench` into ``w``), the force filter (:func:`filter_wrench`), the contact
    classification (:func:`classify_contacts` into ``codes``) and, when a contact touches a target
    feature, the zone check (:func:`in_fixture_zone`; skipped for an empty ``zone``).

    :returns: -1 when the wrench is not finite (nothing else done); else the flags of
        :func:`classify_contacts`, plus 4 when a target feature is touched outside the zone.
    """
    ft_wrench(force, torque, ft_xmat, ft_xpos, ee_xpos, com, weight, w)
    if not filter_wrench(w, wf, wsum, alpha, stats):
        return -1
    flags = classify_contacts(geom, pair_code, codes)
    if flags & 2 and zone.shape[0] > 0 and not in_fixture_zone(zone, part_xpos, frame):
        flags |= 4
    return flags


@_jit
def admittance_update(
    f_e: np.ndarray,
    desired: np.ndarray,
    stiff: np.ndarray,
    has_stiffness: bool,
    disp: np.ndarray,
    vel: np.ndarray,
    coef: np.ndarray,
    vmax_p: float,
    vmax_r: float,
    rot: np.ndarray,
    rot_identity: bool,
    pos_d: np.ndarray,
    out: np.ndarray,
) -> None:
    """The arithmetic of one outer step of the admittance (seed 003 eq. 3 in the exact or Euler
    form of :class:`~lfd_torch.sim.controllers.AdmittanceController`), up to the new command's
    position and rotation increment (the caller composes the quaternion and checks the envelope).

    ``u = f_e - f_d (- K_P disp)`` (task axes); ``xd' = A xd + B u``, ``dx = C xd + E u`` (``coef``
    rows ``A, B, C, E``, (4, 6)); each 3-block of ``xd'`` and ``dx`` scaled by ``vmax / |xd'_block|``
    where that norm exceeds ``vmax``. ``out`` (18,): ``xd'`` (6), ``dx`` (6), the new position
    ``pos_d + R dx[:3]`` (3) and the world rotation increment ``R dx[3:]`` (3), ``R`` = ``rot``
    (3, 3) world-from-task (not applied when ``rot_identity``). The expressions and their order are
    those of the numpy code this replaced (bitwise equal where ``R`` is the identity).
    """
    v1 = out[0:6]
    dx = out[6:12]
    for i in range(6):
        u = f_e[i] - desired[i]
        if has_stiffness:
            u -= stiff[i] * disp[i]
        v1[i] = coef[0, i] * vel[i] + coef[1, i] * u
        dx[i] = coef[2, i] * vel[i] + coef[3, i] * u
    for i0 in (0, 3):
        vmax = vmax_p if i0 == 0 else vmax_r
        nrm = math.sqrt(v1[i0] ** 2 + v1[i0 + 1] ** 2 + v1[i0 + 2] ** 2)
        if nrm > vmax:
            sc = vmax / nrm
            for k in range(i0, i0 + 3):
                v1[k] *= sc
                dx[k] *= sc
    pos = out[12:15]
    dr = out[15:18]
    if rot_identity:
        for i in range(3):
            pos[i] = pos_d[i] + dx[i]
            dr[i] = dx[3 + i]
    else:
        for i in range(3):
            pos[i] = pos_d[i] + (rot[i, 0] * dx[0] + rot[i, 1] * dx[1] + rot[i, 2] * dx[2])
            dr[i] = rot[i, 0] * dx[3] + rot[i, 1] * dx[4] + rot[i, 2] * dx[5]
