"""The Hydra layout: every config composes, the schema rejects typos and wrong types."""

from __future__ import annotations

from importlib import resources

import pytest
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

import lfd_torch.eval  # noqa: F401 - registers the schema
from lfd_torch.eval.config import validate_config

CONF = resources.files("lfd_torch.conf")
GROUPS = ("env", "dataset", "method", "eval", "runtime", "paths", "launcher", "experiment")


def _options(group: str) -> list[str]:
    return sorted(
        p.name.removesuffix(".yaml") for p in CONF.joinpath(group).iterdir() if p.name.endswith(".yaml")
    )


def _compose(overrides=(), return_hydra=False):
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        return compose("config", overrides=list(overrides), return_hydra_config=return_hydra)


def test_configs_ship_inside_the_package():
    assert CONF.joinpath("config.yaml").is_file()
    for g in GROUPS:
        assert _options(g), g
    assert set(_options("method")) == {
        "two_phase",
        "tpgmm_k8",
        "tpgmm_k13",
        "tpgmm_bic",
        "custom",
        "sac",
        "impedance",
    }
    assert {"joblib", "slurm", "submitit_local", "ray_local", "ray_cluster", "basic"} <= set(
        _options("launcher")
    )


@pytest.mark.parametrize("group", [g for g in GROUPS if g != "experiment"])
def test_every_group_option_composes(group):
    for option in _options(group):
        extra = {
            ("dataset", "lerobot"): ["dataset.path=/some/dataset"],
            ("method", "custom"): ["method.name=mine", "method.target=pkg.Mine"],
        }.get((group, option), [])
        cfg = _compose([f"{group}={option}", *extra])
        OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
        validate_config(cfg)


@pytest.mark.parametrize("experiment", _options("experiment"))
def test_every_experiment_composes_as_a_sweep(experiment):
    cfg = _compose([f"experiment={experiment}"], return_hydra=True)
    assert cfg.name == experiment
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"
    params = cfg.hydra.sweeper.params
    assert set(str(params.method).split(",")) == {"two_phase", "tpgmm_k8", "tpgmm_k13", "tpgmm_bic"}
    assert "joblib" in cfg.hydra.launcher._target_
    assert cfg.eval.conditions == ["retrieval", "novel_initial", "novel_goal"]
    assert cfg.dataset.n_demos == 9
    if experiment == "two_phase_vs_tpgmm":
        assert (
            str(params.seed) == "range(5)" and cfg.eval.n_novel_initial >= 50 and cfg.eval.n_novel_goal >= 50
        )


@pytest.mark.parametrize(
    "override, error",
    [
        ("seed=abc", ValidationError),
        ("eval.n_novel_inital=3", ConfigKeyError),  # typo
        ("env.policy_rate=fast", ValidationError),
        ("eval.conditions=retrieval", ValidationError),  # not a list
        ("runtime.resume=maybe", ValidationError),
    ],
)
def test_schema_rejects_typos_and_wrong_types(override, error):
    with pytest.raises((ConfigCompositionException, error)) as ei:
        _compose([override])
    assert override.split("=")[0].split(".")[-1] in str(ei.value) + str(ei.value.__cause__)


def test_yaml_typo_and_appended_keys_are_errors(tmp_path):
    (tmp_path / "experiment").mkdir()
    (tmp_path / "experiment" / "typo.yaml").write_text("# @package _global_\neval:\n  n_novel_inital: 3\n")
    with pytest.raises(ConfigCompositionException):
        _compose([f"hydra.searchpath=[file://{tmp_path}]", "experiment=typo"])
    cfg = _compose(["+eval.n_novel_inital=3"])  # Hydra appends without the schema ...
    with pytest.raises(ConfigKeyError, match="n_novel_inital"):
        validate_config(cfg)  # ... run_experiment refuses it before anything runs


def test_method_params_are_the_policy_configs_and_type_checked():
    from lfd_torch.policies import POLICY_CONFIGS, make_policy

    for name in POLICY_CONFIGS:
        cfg = _compose([f"method={name}"])
        params = OmegaConf.to_container(cfg.method.params, resolve=True)
        assert params == OmegaConf.to_container(OmegaConf.structured(POLICY_CONFIGS[name]))
        assert make_policy(name, **params).name == name
    for bad in ("method.params.band.betaa=3", "method.params.n_approach=abc"):
        with pytest.raises(ConfigCompositionException):
            _compose([bad])


def test_launcher_choice_reaches_hydra():
    for option, target in [
        ("joblib", "JoblibLauncher"),
        ("submitit_local", "LocalLauncher"),
        ("slurm", "SlurmLauncher"),
        ("ray_local", "RayLauncher"),
        ("basic", "BasicLauncher"),
    ]:
        cfg = _compose([f"launcher={option}"], return_hydra=True)
        assert cfg.hydra.launcher._target_.endswith(target), (option, cfg.hydra.launcher._target_)
    cfg = _compose(["experiment=two_phase_vs_tpgmm", "launcher=slurm"], return_hydra=True)
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher")  # the command line wins


def test_configs_are_found_outside_a_checkout(tmp_path):
    """The packaged entry point composes from pkg://lfd_torch.conf in any working directory."""
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "lfd_torch.eval.cli", "--cfg", "job", "experiment=two_phase_vs_tpgmm"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "name: two_phase_vs_tpgmm" in proc.stdout and "n_novel_initial: 50" in proc.stdout
