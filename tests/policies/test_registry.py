"""The policy registry and configs the experiments build on."""

from __future__ import annotations

import dataclasses
import typing

import pytest
from omegaconf import OmegaConf

from lfd_torch.policies import (
    METHOD_NAMES,
    POLICY_CONFIGS,
    SingleTPGMMPolicy,
    TPGMMK13Config,
    TwoPhaseConfig,
    TwoPhasePolicy,
    default_config,
    make_policy,
)


def test_names_and_types() -> None:
    assert METHOD_NAMES == ("two_phase", "tpgmm_k8", "tpgmm_k13", "tpgmm_bic")
    for name in METHOD_NAMES:
        pol = make_policy(name)
        assert pol.name == name
    assert isinstance(make_policy("two_phase"), TwoPhasePolicy)
    k8, k13, bic = (make_policy(n) for n in ("tpgmm_k8", "tpgmm_k13", "tpgmm_bic"))
    assert isinstance(k8, SingleTPGMMPolicy) and k8.config.k == 8 and k13.config.k == 13  # type: ignore[attr-defined]
    assert bic.config.k is None  # type: ignore[attr-defined]
    # one gain set throughout for the baselines, the band from first contact
    assert k8.config.k_pos == 3000.0 and k8.config.band.start == "contact"  # type: ignore[attr-defined]
    assert make_policy("two_phase").config.band.start == "phase"  # type: ignore[attr-defined]


def test_overrides_and_errors() -> None:
    pol = make_policy("two_phase", n_approach=50, tracking={"threshold": 1e-4}, band={"beta": 5.0})
    assert pol.config.n_approach == 50 and pol.config.tracking.threshold == 1e-4  # type: ignore[attr-defined]
    assert pol.config.tracking.timeout_s == 0.1 and pol.config.band.beta == 5.0  # type: ignore[attr-defined]
    pol = make_policy("tpgmm_k13", TPGMMK13Config(n_points=80))
    assert pol.config.n_points == 80 and pol.config.k == 13  # type: ignore[attr-defined]
    pol = make_policy("two_phase", {"approach": {"k": 8}, "assembly": {"k": 5}})
    assert pol.config.approach.k == 8 and pol.config.assembly.k == 5  # type: ignore[attr-defined]
    # a nested mapping merges over that field's own default
    k8 = make_policy("tpgmm_k8", band={"beta": 5.0})
    assert k8.config.band.beta == 5.0 and k8.config.band.start == "contact"  # type: ignore[attr-defined]
    with pytest.raises(KeyError, match="unknown method"):
        make_policy("dmp")
    with pytest.raises(TypeError, match="unknown option"):
        make_policy("two_phase", n_aproach=10)
    with pytest.raises(TypeError, match="unknown option"):
        make_policy("two_phase", tracking={"treshold": 1e-4})


def _plain(tp: object) -> bool:
    allowed = {int, float, bool, str, type(None)}
    origin = typing.get_origin(tp)
    if origin is None:
        return tp in allowed or dataclasses.is_dataclass(tp)
    return all(_plain(a) for a in typing.get_args(tp))


def test_configs_are_structured_config_friendly() -> None:
    for name, cls in POLICY_CONFIGS.items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            assert _plain(hints[f.name]), (name, f.name, hints[f.name])
        assert isinstance(default_config(name), cls)
    assert isinstance(default_config("two_phase"), TwoPhaseConfig)
    for cls in POLICY_CONFIGS.values():
        node = OmegaConf.structured(cls)
        back = OmegaConf.to_object(node)
        assert back == cls()
