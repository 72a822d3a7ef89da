"""Wrist force/torque sensor readings and the project's wrench convention.

Convention (used by recorded demonstrations, the impedance feed-forward and the admittance action)
--------------------------------------------------------------------------------------------------
``w = [f; m]``, shape (6,): the **contact wrench exerted BY the environment ON the held part (and
tool)**, with the weight of everything distal to the sensor (sensor body, tool, held part) removed;
force ``f`` [N] in **world axes**; moment ``m`` [Nm] in world axes **about the EE site point**
(``ee_site``). Pressing the part down onto a table (world z up) reads ``f_z > 0``.

Raw MuJoCo readings: the ``force`` / ``torque`` sensors on ``ft_site`` give the wrench exerted by
the parent (``panda_link7``) on the sensor body's subtree, expressed in the site frame, moment about
the site. Newton-Euler for that subtree (mass ``m_s``, centre of mass ``c``, gravity ``g``)::

    F_parent + m_s g + f_env = m_s a_c

so, quasi-statically (``a_c`` neglected, as a real gravity-compensation module does)::

    f_env        = -R F_parent_site - m_s g
    m_env@site   = -R M_parent_site - (c - p_site) x (m_s g)
    m_env@ee     = m_env@site + (p_site - p_ee) x f_env

The neglected inertial term is ``m_s a_c`` (0.55 kg x the tool acceleration: < 0.5 N for motions
below 1 m/s^2). MuJoCo fills these sensors inside ``mj_step`` from the state *before* integration,
so after ``mj_step`` the reading lags the state by one physics step (1 ms).
"""

from __future__ import annotations

import mujoco
import numpy as np

from lfd_torch.sim import _kernels as _k
from lfd_torch.sim.robot.handles import PandaHandles

__all__ = [
    "FTReader",
    "raw_ft_reading",
    "contact_wrench",
    "contact_wrench_from_contacts",
    "contact_wrench_on_geoms",
    "subtree_geom_mask",
    "world_to_frame",
]


def raw_ft_reading(
    model: mujoco.MjModel, data: mujoco.MjData, handles: PandaHandles | None = None
) -> np.ndarray:
    """Raw sensor wrench ``[F; M]`` exerted by the flange on the sensor body, site frame, shape (6,)."""
    h = handles or PandaHandles.from_model(model)
    return np.concatenate(
        [data.sensordata[h.force_adr : h.force_adr + 3], data.sensordata[h.torque_adr : h.torque_adr + 3]]
    )


def contact_wrench(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    handles: PandaHandles | None = None,
    raw: np.ndarray | None = None,
) -> np.ndarray:
    """Convert the F/T sensor reading into the project convention (module docstring).

    :param raw: a raw reading ``[F; M]`` (site frame, shape (6,)) taken at the current kinematic state;
        defaults to ``data.sensordata``.
    :returns: environment-on-part wrench ``[f; m]``, world axes, moment about ``ee_site``, weight
        removed, shape (6,). (At every physics step use :class:`FTReader`, which caches the views.)
    """
    h = handles or PandaHandles.from_model(model)
    if raw is None:
        force = data.sensordata[h.force_adr : h.force_adr + 3]
        torque = data.sensordata[h.torque_adr : h.torque_adr + 3]
    else:
        r = np.asarray(raw, dtype=np.float64)
        if r.shape != (6,):
            raise ValueError(f"raw F/T reading must have shape (6,), got {r.shape}")
        force, torque = r[:3], r[3:]
    out = np.empty(6)
    _k.ft_wrench(
        np.ascontiguousarray(force),
        np.ascontiguousarray(torque),
        data.site_xmat[h.ft_site_id],
        data.site_xpos[h.ft_site_id],
        data.site_xpos[h.ee_site_id],
        data.subtree_com[h.ft_body_id],
        model.body_subtreemass[h.ft_body_id] * model.opt.gravity,
        out,
    )
    return out


class FTReader:
    """:func:`contact_wrench` of one ``(model, data)`` pair with its views cached, for the 1 kHz loop.

    The sensor subtree's weight ``m g`` is read from the model at construction (masses and gravity
    are constant during an episode).

    :param model / data: a compiled Panda scene and its data.
    :param handles: the scene's :class:`PandaHandles` (looked up when None).
    """

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, handles: PandaHandles | None = None
    ) -> None:
        h = handles or PandaHandles.from_model(model)
        self.data = data
        self._force = data.sensordata[h.force_adr : h.force_adr + 3]
        self._torque = data.sensordata[h.torque_adr : h.torque_adr + 3]
        self._xmat = data.site_xmat[h.ft_site_id]
        self._ps = data.site_xpos[h.ft_site_id]
        self._pe = data.site_xpos[h.ee_site_id]
        self._com = data.subtree_com[h.ft_body_id]
        self._weight = model.body_subtreemass[h.ft_body_id] * model.opt.gravity

    def kernel_args(self) -> tuple[np.ndarray, ...]:
        """The arguments of :func:`lfd_torch.sim._kernels.ft_wrench` before ``out``: the sensor
        views and the weight (force (3,), torque (3,), sensor rotation (9,), sensor position (3,),
        EE-site position (3,), subtree centre of mass (3,), ``m g`` (3,)); views of ``data``."""
        return self._force, self._torque, self._xmat, self._ps, self._pe, self._com, self._weight

    def read(self, out: np.ndarray | None = None, raw: np.ndarray | None = None) -> np.ndarray:
        """The wrench ``[f; m]`` (6,) into ``out`` (a new array when None).

        :param raw: a raw ``[F; M]`` (6,) reading to convert instead of ``data.sensordata``.
        """
        out = np.empty(6) if out is None else out
        if raw is None:
            f, t = self._force, self._torque
        else:
            f, t = raw[:3], raw[3:]
        _k.ft_wrench(f, t, self._xmat, self._ps, self._pe, self._com, self._weight, out)
        return out


def subtree_geom_mask(model: mujoco.MjModel, root: int) -> np.ndarray:
    """Boolean mask (ngeom,) of the geoms on ``root``'s body subtree."""
    in_sub = np.zeros(model.nbody, dtype=bool)
    for body in range(model.nbody):
        j = body
        while j > 0 and j != root:
            j = model.body_parentid[j]
        in_sub[body] = j == root
    return in_sub[model.geom_bodyid]


def contact_wrench_on_geoms(
    model: mujoco.MjModel, data: mujoco.MjData, geom_mask: np.ndarray, point: np.ndarray
) -> np.ndarray:
    """Exact contact wrench on a set of geoms, summed from the active contacts (no sensor model).

    :param geom_mask: (ngeom,) bool, the geoms of the body (or subtree) the wrench acts on.
    :param point: (3,) world point the moment is taken about.
    :returns: ``[f; m]``, world axes, shape (6,) (environment on the geoms).
    """
    out = np.zeros(6)
    c6 = np.zeros(6)
    lever = np.zeros(3)
    for i in range(data.ncon):
        con = data.contact[i]
        if con.efc_address < 0:
            continue
        s1, s2 = geom_mask[con.geom1], geom_mask[con.geom2]
        if s1 == s2:
            continue
        mujoco.mj_contactForce(model, data, i, c6)
        frame = con.frame.reshape(3, 3)  # rows: contact normal (from geom1 to geom2), tangents
        sign = 1.0 if s2 else -1.0  # c6 is the force exerted by geom1 on geom2
        f = sign * (frame.T @ c6[:3])
        out[:3] += f
        mujoco.mju_cross(lever, con.pos - point, f)
        out[3:] += sign * (frame.T @ c6[3:]) + lever
    return out


def contact_wrench_from_contacts(
    model: mujoco.MjModel, data: mujoco.MjData, handles: PandaHandles | None = None
) -> np.ndarray:
    """Exact contact wrench on the sensor subtree summed from the active contacts (no sensor model).

    Same convention as :func:`contact_wrench` (environment on part, world axes, moment about
    ``ee_site``); useful as ground truth and for "clean wrench" recordings. Shape (6,).
    """
    h = handles or PandaHandles.from_model(model)
    mask = subtree_geom_mask(model, h.ft_body_id)
    return contact_wrench_on_geoms(model, data, mask, data.site_xpos[h.ee_site_id])


def world_to_frame(wrench: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Express a wrench (or batch (..., 6)) given in world axes in the axes of a frame.

    :param wrench: ``[f; m]`` in world axes, shape (..., 6).
    :param rotation: frame orientation as a world-from-frame rotation matrix, shape (3, 3).
    :returns: ``[R^T f; R^T m]``, shape (..., 6) (same reference point).
    """
    w = np.asarray(wrench, dtype=np.float64)
    rot = np.asarray(rotation, dtype=np.float64)
    if w.shape[-1] != 6 or rot.shape != (3, 3):
        raise ValueError(f"need wrench (..., 6) and rotation (3, 3), got {w.shape}, {rot.shape}")
    return np.concatenate([w[..., :3] @ rot, w[..., 3:] @ rot], axis=-1)
