"""The seed 000 impedance gain rule, in one place (seed 000 sec. 3.2).

``k_ori = sqrt(k_pos)``, ``d_ori = sqrt(d_pos)``, ``d_pos = 100``; the approaching phase uses
``k_pos = 6000`` N/m, the assembling phase ``3000`` N/m. Everything that turns a stiffness into
gains uses these functions: the policies' :class:`~lfd_torch.policies.base.Command` gains
(:func:`seed000_gains`), the controllers' :class:`~lfd_torch.sim.controllers.ImpedanceGains`, the
task envs' ``"pose"`` action, whose impedance *phase* in [0, 1] moves ``k_pos`` linearly from the
approaching to the assembling stiffness and derives the other gains by the rule (:func:`phase_gains`),
and the command -> action adapter, which maps a stiffness to that phase (:func:`stiffness_phase`).
So a command's gains are exactly the gains the controller runs with, at every stiffness in
[3000, 6000] N/m. Plain Python (no torch, no MuJoCo), so the policies need not import the simulator.
"""

from __future__ import annotations

import math

__all__ = ["K_APPROACHING", "K_ASSEMBLING", "D_POS", "seed000_gains", "phase_gains", "stiffness_phase"]

#: seed 000 sec. 3.2 translational stiffness of the approaching / assembling phase [N/m]
K_APPROACHING, K_ASSEMBLING = 6000.0, 3000.0
#: seed 000 sec. 3.2 translational damping [N s/m] (both phases)
D_POS = 100.0


def seed000_gains(k_pos: float, d_pos: float = D_POS) -> dict[str, float]:
    """``{"k_pos", "k_ori", "d_pos", "d_ori"}`` by the seed 000 rule: ``k_ori = sqrt(k_pos)`` [Nm/rad],
    ``d_ori = sqrt(d_pos)`` [Nm s/rad].

    :param k_pos: translational stiffness [N/m], finite and > 0.
    :param d_pos: translational damping [N s/m], finite and >= 0.
    :raises ValueError: for a stiffness or damping outside those ranges (named).
    """
    k, d = float(k_pos), float(d_pos)
    if not (math.isfinite(k) and k > 0.0):
        raise ValueError(f"k_pos must be a finite stiffness > 0 [N/m], got {k_pos!r}")
    if not (math.isfinite(d) and d >= 0.0):
        raise ValueError(f"d_pos must be a finite damping >= 0 [N s/m], got {d_pos!r}")
    return {"k_pos": k, "k_ori": math.sqrt(k), "d_pos": d, "d_ori": math.sqrt(d)}


def phase_gains(phase: float) -> dict[str, float]:
    """The gains of impedance phase ``phase`` in [0, 1] (the envs' ``"pose"`` action): ``k_pos`` linear
    from :data:`K_APPROACHING` (0) to :data:`K_ASSEMBLING` (1), ``d_pos`` = :data:`D_POS`, the
    rotational gains by :func:`seed000_gains`.

    :raises ValueError: for a phase outside [0, 1] or not finite.
    """
    p = float(phase)
    if not (0.0 <= p <= 1.0):
        raise ValueError(f"impedance phase must lie in [0, 1], got {phase!r}")
    return seed000_gains((1.0 - p) * K_APPROACHING + p * K_ASSEMBLING, D_POS)


def stiffness_phase(k_pos: float) -> float:
    """The impedance phase in [0, 1] whose :func:`phase_gains` have translational stiffness ``k_pos``
    (0 at :data:`K_APPROACHING`, 1 at :data:`K_ASSEMBLING`, linear between).

    :raises ValueError: for ``k_pos`` outside [K_ASSEMBLING, K_APPROACHING] (1e-6 N/m slack).
    """
    k = float(k_pos)
    if not (K_ASSEMBLING - 1e-6 <= k <= K_APPROACHING + 1e-6):
        raise ValueError(f"k_pos must lie in [{K_ASSEMBLING}, {K_APPROACHING}] N/m, got {k_pos!r}")
    return min(1.0, max(0.0, (K_APPROACHING - k) / (K_APPROACHING - K_ASSEMBLING)))
