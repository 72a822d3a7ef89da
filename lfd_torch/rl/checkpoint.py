"""Checkpoints of SB3 off-policy agents as tensors only: they load with ``torch.load(weights_only=True)``.

SB3's own ``save`` pickles the replay buffer and parts of the model (arbitrary code runs on load).
Here a checkpoint is one ``torch.save`` of a dict holding only tensors, numbers, strings and plain
containers:

* ``params``: SB3's own list of state dicts (``_get_torch_save_params``): the policy (actor, critics,
  target critics), every optimiser, and its torch variables (SAC's ``log_ent_coef``);
* ``buffer``: the replay buffer's arrays (observations, next observations, actions, rewards, dones,
  timeouts) as tensors, with ``pos`` / ``full``;
* ``counters``: ``num_timesteps``, ``_episode_num``, ``_n_updates``;
* ``rng``: torch's CPU generator, numpy's global generator (SB3 samples the buffer with it), Python's
  ``random`` and the action space's generator (SB3's warm-up actions);
* ``extra``: whatever the agent adds (its training records, update history), same rules.

Written atomically (temp file renamed over the target): a kill leaves the previous checkpoint intact.
A resumed run repeats an uninterrupted one exactly on the CPU (the agents' default device: the networks
are 32 x 2); on a CUDA device the CUDA generator is not saved, so a resume there is not bit-exact.
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.utils import get_device

__all__ = ["algorithm_state", "load_algorithm_state", "save_checkpoint", "load_checkpoint"]

_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def _np_state() -> dict[str, Any]:
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return {
        "name": name,
        "keys": torch.from_numpy(keys.astype(np.int64)),
        "pos": int(pos),
        "has_gauss": int(has_gauss),
        "cached": float(cached),
    }


def _set_np_state(s: dict[str, Any]) -> None:
    np.random.set_state(
        (s["name"], s["keys"].numpy().astype(np.uint32), s["pos"], s["has_gauss"], s["cached"])
    )


def _py_state() -> dict[str, Any]:
    version, internal, gauss = random.getstate()
    return {"version": version, "internal": torch.tensor(internal, dtype=torch.int64), "gauss": gauss}


def _set_py_state(s: dict[str, Any]) -> None:
    random.setstate((s["version"], tuple(int(x) for x in s["internal"].tolist()), s["gauss"]))


def algorithm_state(model: OffPolicyAlgorithm) -> dict[str, Any]:
    """Everything needed to continue training ``model`` exactly (see the module docstring)."""
    names, variables = model._get_torch_save_params()
    params = {n: v for n, v in model.get_parameters().items()}
    tvars = {}
    for n in variables:
        v = model
        for part in n.split("."):
            v = getattr(v, part)
        tvars[n] = None if v is None else v.detach().clone()
    rb = model.replay_buffer
    if rb is None:
        raise ValueError("the model has no replay buffer to save")
    buf: dict[str, Any] = {"pos": int(rb.pos), "full": bool(rb.full)}
    for k in _BUFFER_ARRAYS:
        a = getattr(rb, k, None)
        if a is not None:
            buf[k] = torch.from_numpy(np.ascontiguousarray(a).copy())
    space_rng = model.action_space.np_random.bit_generator.state
    return {
        "format": "lfd_torch.rl.checkpoint/1",
        "algorithm": type(model).__name__,
        "params": params,
        "torch_variables": tvars,
        "buffer": buf,
        "counters": {
            "num_timesteps": int(model.num_timesteps),
            "episode_num": int(model._episode_num),
            "n_updates": int(model._n_updates),
        },
        "rng": {
            "torch": torch.get_rng_state(),
            "numpy": _np_state(),
            "python": _py_state(),
            "action_space": space_rng,
        },
    }


def load_algorithm_state(model: OffPolicyAlgorithm, state: dict[str, Any]) -> None:
    """Restore :func:`algorithm_state` into a freshly built ``model`` of the same configuration."""
    if state.get("format") != "lfd_torch.rl.checkpoint/1":
        raise ValueError(f"not an lfd_torch RL checkpoint (format {state.get('format')!r})")
    if state["algorithm"] != type(model).__name__:
        raise ValueError(f"checkpoint of a {state['algorithm']}, cannot load into a {type(model).__name__}")
    model.set_parameters(state["params"], exact_match=True, device=get_device(model.device))
    for n, v in state["torch_variables"].items():
        if v is None:
            continue
        target = model
        for part in n.split("."):
            target = getattr(target, part)
        target.data.copy_(v)
    rb = model.replay_buffer
    assert rb is not None
    buf = state["buffer"]
    for k in _BUFFER_ARRAYS:
        if k in buf:
            a = getattr(rb, k)
            src = buf[k].numpy()
            if a.shape != src.shape:
                raise ValueError(f"replay buffer {k}: checkpoint shape {src.shape} != model {a.shape}")
            a[...] = src
    rb.pos, rb.full = int(buf["pos"]), bool(buf["full"])
    c = state["counters"]
    model.num_timesteps = c["num_timesteps"]
    model._episode_num = c["episode_num"]
    model._n_updates = c["n_updates"]
    r = state["rng"]
    torch.set_rng_state(r["torch"])
    _set_np_state(r["numpy"])
    _set_py_state(r["python"])
    model.action_space.np_random.bit_generator.state = r["action_space"]


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` atomically to ``path`` (``torch.save``; tensors and plain data only)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint with ``weights_only=True`` (no arbitrary code is unpickled)."""
    return torch.load(Path(path), map_location="cpu", weights_only=True)
