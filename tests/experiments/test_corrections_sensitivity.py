"""Seed 001's sensitivity study (``experiment=corrections_sensitivity``): the experiment composes on
method=corrections_std, each variant of ``conf/sensitivity`` changes exactly its own parameter and
keeps every other default, and the report tells the variants apart by their recorded settings."""

from __future__ import annotations

import math
from dataclasses import asdict
from importlib import resources

import pytest
from hydra import compose, initialize_config_module
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

import lfd_torch.eval  # noqa: F401 - registers the schema
from lfd_torch.eval.config import validate_config
from lfd_torch.eval.results import EpisodeRecord, RunResults
from lfd_torch.policies.corrections import CorrectionPolicyConfig
from lfd_torch.policies.corrections_report import sensitivity_report, sensitivity_summary

VARIANTS = sorted(
    p.name.removesuffix(".yaml")
    for p in resources.files("lfd_torch.conf").joinpath("sensitivity").iterdir()
    if p.name.endswith(".yaml")
)
#: what each variant must change in method.params (besides its name), and nothing else
EXPECTED = {
    "default": {},
    "alpha_0.25": {"alpha": 0.25},
    "alpha_0.5": {"alpha": 0.5},
    "sigma_y_1e-6": {"sigma_y": 1e-6},
    "sigma_y_1e-2": {"sigma_y": 1e-2},
    "noise_0": {"operator.noise_position": 0.0, "operator.noise_yaw_deg": 0.0, "operator.noise_joint": 0.0},
    "noise_3x": {
        "operator.noise_position": 0.0015,
        "operator.noise_yaw_deg": 1.5,
        "operator.noise_joint": 0.0015,
    },
    "bias_0": {"operator.bias": 0.0},
    "bias_0.5": {"operator.bias": 0.5},
    "error_rate_0": {"operator.error_rate": 0.0},
    "error_rate_0.3": {"operator.error_rate": 0.3},
    "k_4": {"k": 4},
    "k_8": {"k": 8},
    "train_seed_310000": {"train_seed": 310000},
    "train_seed_320000": {"train_seed": 320000},
}
#: demonstration sets 0-14 whose uncorrected corrections_std GMR collided (episode 0 of
#: results/corrections_insert_rotate, rerun at the run-seed fix: the same sets as before it)
COLLIDING_SETS = "0,3,4,8,12,14"


def _compose(overrides=(), return_hydra=False):
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        return compose("config", overrides=list(overrides), return_hydra_config=return_hydra)


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_the_experiment_composes_on_corrections_std_and_sweeps_every_variant():
    cfg = _compose(["experiment=corrections_sensitivity"], return_hydra=True)
    params = cfg.hydra.sweeper.params
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN" and "joblib" in cfg.hydra.launcher._target_
    assert set(str(params.sensitivity).split(",")) == set(VARIANTS) == set(EXPECTED)
    assert str(params.seed) == COLLIDING_SETS and str(params.method) == "corrections_std"
    # one directory per (variant, seed): <variant>/seed_<s>
    one = _compose(["experiment=corrections_sensitivity", "sensitivity=k_4", "seed=3"], return_hydra=True)
    HydraConfig.instance().set_config(one)
    try:
        assert one.hydra.sweep.subdir == "k_4/seed_3"
    finally:
        HydraConfig.instance().cfg = None
    assert "SensitivityReportOnMultirunEnd" in cfg.hydra.callbacks.sensitivity_report._target_
    job = _compose(["experiment=corrections_sensitivity"])
    validate_config(job)
    # the default variant is method=corrections_std exactly
    assert job.method == _compose(["method=corrections_std"]).method
    assert job.env.env_id == "lfd_torch/InsertRotate-v0" and job.env.abort_on_collision
    assert job.eval.conditions == ["insert_rotate_start"]
    assert job.eval.condition_params.insert_rotate_start.n_episodes == 10


@pytest.mark.parametrize("variant", VARIANTS)
def test_each_variant_applies_exactly_its_override_and_keeps_the_other_defaults(variant):
    base = OmegaConf.to_container(_compose(["experiment=corrections_sensitivity"]), resolve=True)
    cfg_node = _compose(["experiment=corrections_sensitivity", f"sensitivity={variant}"])
    validate_config(cfg_node)
    cfg = OmegaConf.to_container(cfg_node, resolve=True)
    name = "corrections_std" if variant == "default" else f"corrections_std.{variant}"
    assert cfg["method"]["name"] == cfg["method"]["params"]["name"] == name
    # everything outside method.params is the default's (method.name aside)
    for key in set(base) | set(cfg):
        if key != "method":
            assert cfg.get(key) == base.get(key), key
    assert cfg["method"]["target"] == base["method"]["target"]
    a, b = _flat(base["method"]["params"]), _flat(cfg["method"]["params"])
    # a key method=corrections_std leaves out (train_seed) is the policy config's default there
    defaults = _flat(asdict(CorrectionPolicyConfig()))
    assert set(a) <= set(b) <= set(defaults) | {"name"}
    changed = {k: b[k] for k in b if k != "name" and a.get(k, defaults.get(k)) != b[k]}
    assert changed == EXPECTED[variant]


def _episode(method, seed, i, *, stage, success, reason, corrections=0.0, wrong=0.0):
    return EpisodeRecord(
        method=method,
        condition="train" if stage == "train" else "insert_rotate_start",
        seed=seed,
        episode=i,
        success=success,
        failure_reason=reason,
        executed_path_length=0.1,
        duration_s=5.0,
        peak_force=1.0,
        stage=stage,
        metrics={"corrections_used": corrections, "operator_wrong": wrong, "bic_k": 10.0},
    )


def _write_run(root, method, seed, params, until, n_eval_ok):
    """A complete run: ``until`` corrections before the first collision-free training episode
    (None: 3 collisions, never succeeded), then 2 evaluation episodes of which ``n_eval_ok`` succeed."""
    eps = []
    n_fail = 3 if until is None else until
    for i in range(n_fail):
        eps.append(_episode(method, seed, i, stage="train", success=False, reason="unexpected_collision",
                            corrections=float(i), wrong=float(i == 0)))  # fmt: skip
    if until is not None:
        eps.append(_episode(method, seed, until, stage="train", success=True, reason="none",
                            corrections=float(until)))  # fmt: skip
    for j in range(2):
        ok = j < n_eval_ok
        reason = "none" if ok else "unexpected_collision"
        eps.append(_episode(method, seed, j, stage="eval", success=ok, reason=reason))
    RunResults(
        experiment="corrections_sensitivity",
        method=method,
        seed=seed,
        config={"method": {"name": method, "params": {"name": method, **params}}},
        config_hash="x",
        provenance={},
        complete=True,
        episodes=eps,
    ).write(root / method / f"seed_{seed}" / "results.json")


REF = {"alpha": 1.0, "k": None, "operator": {"bias": 0.25, "noise_position": 0.0005, "noise_yaw_deg": 0.5,
                                           "noise_joint": 0.0005, "error_rate": 0.1}}  # fmt: skip


def _with(**changes):
    p = {**REF, "operator": dict(REF["operator"])}
    for k, v in changes.items():
        if k.startswith("operator_"):
            p["operator"][k.removeprefix("operator_")] = v
        else:
            p[k] = v
    return p


def test_the_sensitivity_summary_groups_variants_by_the_parameter_they_change(tmp_path):
    for seed, until in ((0, 2), (3, 1), (4, 0)):
        _write_run(tmp_path, "corrections_std", seed, REF, until, 2)
    for seed, until in ((0, None), (3, 4)):  # alpha 0.5 on two of the three sets
        _write_run(tmp_path, "corrections_std.alpha_0.5", seed, _with(alpha=0.5), until, 1)
    for seed in (0, 3, 4):
        _write_run(tmp_path, "corrections_std.bias_0", seed, _with(operator_bias=0.0), 1, 2)
    s = sensitivity_summary(tmp_path)
    assert list(s["parameters"]) == ["alpha", "operator bias"]
    # rows in ascending value: alpha 0.5, then the reference's 1.0
    alpha, ref = s["parameters"]["alpha"]
    assert (alpha["method"], ref["method"]) == ("corrections_std.alpha_0.5", "corrections_std")
    # compared over the sets both have: 0 and 3
    assert ref["seeds"] == alpha["seeds"] == [0, 3] and ref["sets"] == 2
    assert ref["value"] == {"alpha": 1.0} and alpha["value"] == {"alpha": 0.5}
    assert ref["corrections_until_success"] == [2, 1] and alpha["corrections_until_success"] == [None, 4]
    assert alpha["never"] == 1 and alpha["mean_sd"] == (4.0, 0.0)
    assert ref["success_after_1"] == 0.5 and ref["success_after_2"] == 1.0 and alpha["success_after_2"] == 0.0
    assert alpha["eval_success"] == (2, 4) and ref["eval_success"] == (4, 4)
    assert alpha["uncorrected_collided"] == 2 and alpha["wrong_corrections"] == 2.0
    assert "bias 0.25" in alpha["settings"]["operator"] and "alpha 0.5" in alpha["settings"]["model"]
    bias, ref_b = s["parameters"]["operator bias"]
    assert ref_b["seeds"] == [0, 3, 4] and bias["value"] == {"operator.bias": 0.0}
    assert bias["corrections_until_success"] == [1, 1, 1] and math.isclose(ref_b["mean_sd"][0], 1.0)
    md = sensitivity_report(tmp_path)
    assert "### alpha" in md and "| 0.5 | corrections_std.alpha_0.5 | 2 | 2 | 4.00 ± 0.00; never 1 |" in md
    assert (tmp_path / "sensitivity.png").stat().st_size > 0
    assert (tmp_path / "sensitivity_report.json").exists()


def test_a_variant_that_changes_two_parameters_is_an_error(tmp_path):
    _write_run(tmp_path, "corrections_std", 0, REF, 1, 2)
    _write_run(tmp_path, "corrections_std.mixed", 0, _with(alpha=0.5, operator_bias=0.0), 1, 2)
    with pytest.raises(ValueError, match=r"corrections_std\.mixed.*changes \['alpha', 'operator\.bias'\]"):
        sensitivity_summary(tmp_path)


def test_a_missing_reference_is_an_error(tmp_path):
    _write_run(tmp_path, "corrections_std.alpha_0.5", 0, _with(alpha=0.5), 1, 2)
    with pytest.raises(ValueError, match="no complete run of the reference method 'corrections_std'"):
        sensitivity_summary(tmp_path)
