"""Method names -> policy classes and configs: the one place the experiments look policies up.

>>> policy = make_policy("tpgmm_k13", n_points=150)      # keyword overrides of the config
>>> policy = make_policy("two_phase", cfg)                # cfg: TwoPhaseConfig, a mapping or a DictConfig

``POLICY_CONFIGS[name]`` is the dataclass a Hydra structured config of that method mirrors.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from lfd_torch.policies.base import Policy
from lfd_torch.policies.config import POLICY_CONFIGS, TPGMMBaselineConfig, build_config
from lfd_torch.policies.tpgmm_baseline import SingleTPGMMPolicy
from lfd_torch.policies.two_phase import TwoPhasePolicy

__all__ = ["POLICY_CONFIGS", "METHOD_NAMES", "make_policy", "default_config"]

METHOD_NAMES: tuple[str, ...] = tuple(POLICY_CONFIGS)


def _two_phase(cfg: Any) -> Policy:
    return TwoPhasePolicy(cfg)


def _baseline(name: str) -> Callable[[Any], Policy]:
    def build(cfg: Any) -> Policy:
        assert isinstance(cfg, TPGMMBaselineConfig)
        return SingleTPGMMPolicy(cfg, name=name)

    return build


_BUILDERS: dict[str, Callable[[Any], Policy]] = {
    "two_phase": _two_phase,
    "tpgmm_k8": _baseline("tpgmm_k8"),
    "tpgmm_k13": _baseline("tpgmm_k13"),
    "tpgmm_bic": _baseline("tpgmm_bic"),
}


def default_config(name: str) -> Any:
    """The default config dataclass instance of method ``name``."""
    if name not in POLICY_CONFIGS:
        raise KeyError(f"unknown method {name!r}; known: {list(POLICY_CONFIGS)}")
    return POLICY_CONFIGS[name]()


def make_policy(name: str, config: Any = None, **overrides: Any) -> Policy:
    """An unfitted policy of method ``name`` (``two_phase``, ``tpgmm_k8``, ``tpgmm_k13``, ``tpgmm_bic``).

    :param config: the method's config dataclass, a (nested) mapping / DictConfig, or None (defaults).
    :param overrides: config fields (nested ones as mappings) merged over ``config``.
    :raises KeyError: unknown method; ``TypeError``: unknown config option.
    """
    if name not in _BUILDERS:
        raise KeyError(f"unknown method {name!r}; known: {list(_BUILDERS)}")
    cfg = build_config(POLICY_CONFIGS[name], config, **overrides)
    policy = _BUILDERS[name](cfg)
    policy.name = name
    return policy
