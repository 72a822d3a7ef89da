r"""Adapters between the LfD policies' impedance interface and the task env's actions / observations.

The LfD policies think in impedance commands (:class:`~lfd_torch.policies.base.Command`: target pose,
stiffness, feed-forward wrench) and impedance observations (measured pose and contact wrench). The
env's ``"pose"`` action mode (PCB task, and the peg in its pose mode) is the 14-d vector
``[p (3), q (4), w_ff (6), gain phase (1)]``; these functions translate, so the runner never sees
stiffness or plans.

Gains: the env's ``"pose"`` action carries an impedance *phase* in [0, 1] that moves ``k_pos``
linearly from seed 000's approaching (6000 N/m) to its assembling (3000 N/m) stiffness and derives
the other gains by the seed 000 rule (``k_ori = sqrt(k_pos)``, ``d_pos = 100``, ``d_ori = 10``; one
rule, :mod:`lfd_torch.impedance`), so ``Command.k_pos`` maps to ``phase = (6000 - k_pos) / 3000`` and
the controller runs with ``seed000_gains(k_pos)`` at every stiffness in [3000, 6000] N/m. Explicit
``Command.gains`` are checked against those; a ``k_pos`` outside [3000, 6000] or gains the env
cannot apply raise ``ValueError`` rather than being silently changed.

Observation: the env's default observation ``[ee_pos (3), ee_quat (4), ...]`` gives the measured pose;
the wrench is ``info["wrench_mean"]`` (mean over the last env step's physics steps, the anti-aliased
reading the demonstrations were recorded with; ``info["wrench"]`` at the reset).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from lfd_torch.eval.method import EnvRequirements
from lfd_torch.impedance import K_APPROACHING, K_ASSEMBLING, phase_gains, stiffness_phase

if TYPE_CHECKING:
    from lfd_torch.eval.method import Observation
    from lfd_torch.policies.base import Command, ImpedanceObservation

__all__ = [
    "K_APPROACH",
    "K_ASSEMBLE",
    "POSE_ACTION",
    "command_to_action",
    "gain_phase",
    "impedance_arrays",
    "impedance_observation",
    "pose_action",
]

#: seed 000 sec. 3.2 stiffness of the approaching / assembling phase [N/m] (the env's phase 0 / 1)
K_APPROACH, K_ASSEMBLE = K_APPROACHING, K_ASSEMBLING

_ZEROS6 = np.zeros(6)
_ZEROS6.flags.writeable = False

#: what the LfD policies need from the env: 14-d pose actions, the default (pose-first) observation
POSE_ACTION = EnvRequirements(action_mode="pose", env_kwargs={"observation_mode": "default"})


def _np(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        if x.dtype == torch.float64 and x.device.type == "cpu" and not x.requires_grad:
            return x.numpy()  # the commands' usual case: a view, no conversion
        return x.detach().cpu().double().numpy()
    return np.asarray(x, dtype=np.float64)


#: (k_pos, rtol, gains items) -> gain phase of the checks that passed (commands repeat a few gain
#: sets; the check is a pure function of these values)
_CHECKED: dict[tuple[Any, ...], float] = {}


def gain_phase(k_pos: float, gains: dict[str, float] | None = None, rtol: float = 1e-9) -> float:
    """The env's gain phase for ``k_pos``, after checking explicit ``gains`` against the env's gains
    (:func:`command_to_action`'s check; a tracking policy calls it once per phase and plan).

    :raises ValueError: ``k_pos`` outside [3000, 6000] N/m, or ``gains`` the env cannot apply.
    """
    k = float(k_pos)
    key = (k, rtol, None if gains is None else tuple(gains.items()))
    phase = _CHECKED.get(key)
    if phase is not None:
        return phase
    phase = stiffness_phase(k)
    if gains is not None:
        env_g = phase_gains(phase)
        for name, v in gains.items():
            ref = env_g.get(name)
            if ref is None or abs(float(v) - ref) > rtol * max(abs(ref), 1.0):
                raise ValueError(
                    f"Command.gains[{name!r}] = {v} cannot be applied: the env's pose action sets "
                    f"{ref} at k_pos = {k} (k_pos linear in the impedance phase, the other gains by the "
                    "seed 000 rule, lfd_torch.impedance)"
                )
    if len(_CHECKED) < 256:
        _CHECKED[key] = phase
    return phase


def pose_action(
    position: np.ndarray, quaternion: np.ndarray, wrench_ff: np.ndarray | None, phase: float
) -> np.ndarray:
    """The 14-d ``"pose"`` action ``[p (3), q / |q| (4), w_ff (6), gain phase (1)]`` from float64
    arrays (the layout of :func:`command_to_action`; ``wrench_ff`` None = zeros). A fresh array."""
    out = np.empty(14)
    out[:3] = position
    q = quaternion
    out[3:7] = q / max(math.sqrt(float(np.dot(q, q))), 1e-12)  # np.linalg.norm's own formula for a vector
    out[7:13] = _ZEROS6 if wrench_ff is None else wrench_ff
    out[13] = phase
    return out


def command_to_action(cmd: Command, rtol: float = 1e-9) -> np.ndarray:
    """The env's 14-d ``"pose"`` action ``[p (3), q (4), w_ff (6), gain phase (1)]`` for a command.

    The phase is :func:`lfd_torch.impedance.stiffness_phase` of ``cmd.k_pos``; the env then applies
    :func:`lfd_torch.impedance.phase_gains` of it, i.e. ``seed000_gains(k_pos)`` exactly.

    :param rtol: explicit ``cmd.gains`` must match those gains within this relative tolerance.
    :raises ValueError: ``k_pos`` outside [3000, 6000] N/m, or ``gains`` the env cannot apply (e.g. a
        ``d_pos`` other than 100 N s/m, or ``k_ori`` off the ``sqrt(k_pos)`` rule).
    """
    phase = gain_phase(cmd.k_pos, cmd.gains, rtol)
    w = None if cmd.wrench_ff is None else _np(cmd.wrench_ff)
    return pose_action(_np(cmd.position), _np(cmd.quaternion), w, phase)


def impedance_arrays(observation: Observation) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """The policies' view of an env observation (module docstring) as float64 numpy copies:
    ``(time [s], ee_position (3,), ee_quaternion (4,), wrench (6,))`` (what
    :func:`impedance_observation` wraps into tensors; the tracking policies' command path takes
    these arrays directly).

    :raises ValueError: the env observation is not the default pose-first vector.
    """
    obs = np.asarray(observation.obs)
    if obs.ndim != 1 or obs.shape[0] < 7:
        raise ValueError(
            f"the LfD policies need the env's default observation [ee_pos, ee_quat, ...], got shape "
            f"{obs.shape} (observation_mode must be 'default')"
        )
    info = observation.info
    w = info.get("wrench_mean", info.get("wrench", _ZEROS6))
    return (
        float(observation.time_s),
        np.array(obs[:3], dtype=np.float64),  # copies
        np.array(obs[3:7], dtype=np.float64),
        np.array(w, dtype=np.float64).reshape(6),
    )


def impedance_observation(observation: Observation) -> ImpedanceObservation:
    """:func:`impedance_arrays` as an :class:`~lfd_torch.policies.base.ImpedanceObservation` (tensors).

    :raises ValueError: the env observation is not the default pose-first vector.
    """
    from lfd_torch.policies.base import ImpedanceObservation

    t, p, q, w = impedance_arrays(observation)
    return ImpedanceObservation(
        time=t, ee_position=torch.from_numpy(p), ee_quaternion=torch.from_numpy(q), wrench=torch.from_numpy(w)
    )
