"""The Hydra layout: every config composes, the schema rejects typos and wrong types."""

from __future__ import annotations

import copy
import functools
import re
from importlib import resources

import pytest
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException
from hypothesis import given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

import lfd_torch.eval  # noqa: F401 - registers the schema
from lfd_torch.eval.config import CONDITIONS, validate_config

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
        "two_phase_k8_5",
        "tpgmm_k8",
        "tpgmm_k13",
        "tpgmm_bic",
        "custom",
        "sac",
        "sac_gp",
        "sac_gp_critic",
        "sac_gp_scaled",
        "sac_scaled",
        "impedance",
        "trunk_quaternion",  # seed 004 (issue 15)
        "trunk_quaternion_outputs",
        "trunk_tangent",
        "trunk_track_quaternion",
        "trunk_track_tangent",
        "corrections",
        "corrections_std",
        "redemonstration",
        "no_correction",
        "tpgmm_corrections",  # seed 001's TP-GMM extension (issue 13)
        "tpgmm_no_correction",
        "tpgmm_corrections_precise",  # issue 13's tight receptacle: the precise operator
        "ddpg",  # seed 002 (issue 16)
        "ddpg_td3",  # its TD3-corrected variant
        "ddpg_demo",  # its variant from demonstrations (issue 16)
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
    assert "joblib" in cfg.hydra.launcher._target_
    validate_config(_compose([f"experiment={experiment}"]))
    if experiment.startswith("sac_peg"):
        # seed 003: SAC against the pure impedance baseline, angle grid with the sec. 5.1 lateral noise;
        # sac_peg_scaled runs the SAC variant alone under sac_peg's conditions (its baseline: sac_peg's)
        methods = {"sac_scaled"} if experiment == "sac_peg_scaled" else {"sac", "impedance"}
        assert set(str(params.method).split(",")) == methods
        assert cfg.env.env_id == "lfd_torch/PegInHole-v0" and cfg.dataset.source == "none"
        assert cfg.eval.conditions == ["angular_error"] and cfg.eval.periodic.condition == "peg_start"
        ang = cfg.eval.condition_params.angular_error
        assert min(ang.angles_deg) == 0 and max(ang.angles_deg) == 6 and ang.lateral_error == 1e-4
        if experiment == "sac_peg_scaled":
            ref = _compose(["experiment=sac_peg"])
            assert cfg.eval == ref.eval and cfg.budget == ref.budget and cfg.env == ref.env
            assert str(params.seed) == "range(5)"
        if experiment == "sac_peg":
            assert str(params.seed) == "range(5)" and cfg.budget.episodes == 135
            assert list(ang.angles_deg) == [0, 1, 2, 3, 4, 5, 6] and ang.episodes_per_angle >= 20
        return
    if experiment.startswith("sac_gp_peg"):
        # seed 003 sec. 5.2: model-accelerated SAC against plain SAC, angle grid up to Table 2's 8 deg
        assert cfg.env.env_id == "lfd_torch/PegInHole-v0" and cfg.dataset.source == "none"
        assert cfg.eval.conditions == ["angular_error"] and cfg.eval.periodic.condition == "peg_start"
        ang = cfg.eval.condition_params.angular_error
        assert min(ang.angles_deg) == 0 and ang.lateral_error == 1e-4
        assert any("criterion" in t for t in cfg.tags)
        if experiment == "sac_gp_peg":
            assert set(str(params.method).split(",")) == {"sac_gp", "sac"}
            assert str(params.seed) == "range(5)" and cfg.budget.episodes == 135
            assert list(ang.angles_deg) == list(range(9)) and ang.episodes_per_angle >= 20
        elif experiment == "sac_gp_peg_quick_variants":  # the variants under the quick conditions
            assert set(str(params.method).split(",")) == {"sac_gp_critic", "sac_gp_scaled", "sac_scaled"}
            ref = _compose(["experiment=sac_gp_peg_quick"])
            assert cfg.eval == ref.eval and cfg.budget == ref.budget and cfg.env == ref.env
        else:
            assert set(str(params.method).split(",")) == {"sac_gp", "sac", "impedance"}
        return
    if experiment.startswith("trunk_"):
        # seed 004: the quaternion-matrix and the tangent-space full-pose TP-GMM on the trunk
        track = experiment.startswith("trunk_tracking")
        assert cfg.env.env_id == ("lfd_torch/TrunkTrack-v0" if track else "lfd_torch/TrunkReach-v0")
        assert cfg.dataset.n_demos == (6 if track else 8) and cfg.dataset.randomize_goal
        assert cfg.eval.conditions == ["trunk_retrieval", "trunk_novel"]
        prefix = "trunk_track_" if track else "trunk_"
        expected = {prefix + "quaternion", prefix + "tangent"}
        if not track:  # the paper's product-then-GMR and per-frame GMR for the quaternion form
            expected.add("trunk_quaternion_outputs")
        assert set(str(params.method).split(",")) == expected
        if not experiment.endswith("_quick"):
            assert str(params.seed) == "range(5)" and cfg.eval.condition_params.trunk_novel.n_episodes >= 50
        return
    if experiment.startswith("ddpg_snap_fit"):
        # seed 002: DDPG pose adjustment, the snap-fit's own start distribution and Table 1's positions;
        # ddpg_snap_fit_td3 / ddpg_snap_fit_demo run the TD3-corrected variant / DDPG from
        # demonstrations alone under ddpg_snap_fit's conditions
        variant = {"ddpg_snap_fit_td3": "ddpg_td3", "ddpg_snap_fit_demo": "ddpg_demo"}
        assert str(params.method) == variant.get(experiment, "ddpg")
        assert cfg.env.env_id == "lfd_torch/SnapFit-v0" and cfg.dataset.source == "none"
        assert cfg.eval.conditions == ["snap_start", "snap_positions"]
        assert cfg.eval.periodic.condition == "snap_start"
        if experiment in ("ddpg_snap_fit", "ddpg_snap_fit_td3", "ddpg_snap_fit_demo"):
            assert str(params.seed) == "range(5)" and cfg.budget.episodes == 1200
            assert cfg.eval.condition_params.snap_positions.episodes_per_position >= 200
        return
    if experiment == "corrections_sensitivity":
        # seed 001's sensitivity study: variants of corrections_std (test_corrections_sensitivity.py)
        assert str(params.method) == "corrections_std" and "default" in str(params.sensitivity).split(",")
        assert cfg.env.env_id == "lfd_torch/InsertRotate-v0" and cfg.env.abort_on_collision
        return
    if experiment == "corrections_tpgmm_tight":
        # issue 13: the TP-GMM corrections where they matter -- demonstrations on the 2 mm prototype
        # (task_kwargs empty), roll-outs in the 0.5 mm receptacle, two operators
        assert set(str(params.method).split(",")) == {
            "tpgmm_corrections",
            "tpgmm_corrections_precise",
            "tpgmm_no_correction",
            "corrections_std",
        }
        assert cfg.env.env_id == "lfd_torch/InsertRotateTight-v0" and cfg.env.abort_on_collision
        assert cfg.env.task == "insert_rotate" and dict(cfg.env.task_kwargs) == {}
        assert cfg.eval.conditions == ["insert_rotate_start", "insert_rotate_novel_target"]
        assert cfg.eval.condition_params.insert_rotate_novel_target.n_episodes >= 50
        assert str(params.seed) == "range(0,10)" and cfg.hydra.launcher.n_jobs == 1
        return
    if experiment.startswith("corrections_tpgmm_insert_rotate"):
        # seed 001's TP-GMM extension: corrected / uncorrected TP-GMM against the joint-space method,
        # on >= 50 novel receptacle poses
        assert set(str(params.method).split(",")) == {
            "tpgmm_corrections",
            "tpgmm_no_correction",
            "corrections",
            "corrections_std",
        }
        assert cfg.env.env_id == "lfd_torch/InsertRotate-v0" and cfg.env.abort_on_collision
        assert cfg.eval.conditions == ["insert_rotate_start", "insert_rotate_novel_target"]
        assert cfg.eval.condition_params.insert_rotate_novel_target.n_episodes >= 50
        if experiment == "corrections_tpgmm_insert_rotate":
            assert str(params.seed) == "range(0,20)"
        return
    if experiment.startswith("corrections_insert_rotate"):
        # seed 001: corrections (both readings of eq. 8's sigma_x) against re-demonstration / none
        assert set(str(params.method).split(",")) == {
            "corrections",
            "corrections_std",
            "redemonstration",
            "no_correction",
        }
        assert cfg.env.env_id == "lfd_torch/InsertRotate-v0" and cfg.env.abort_on_collision
        assert cfg.eval.conditions == ["insert_rotate_start"] and cfg.dataset.source == "demonstrator"
        if experiment == "corrections_insert_rotate":
            assert str(params.seed) == "range(0,20)"  # >= 20 demonstration sets
        return
    methods = {"two_phase", "tpgmm_k8", "tpgmm_k13", "tpgmm_bic"}
    if experiment in ("two_phase_vs_tpgmm_v1", "two_phase_vs_tpgmm_v2"):  # issue 10: the paper's K too
        methods |= {"two_phase_k8_5"}
    assert set(str(params.method).split(",")) == methods
    assert cfg.eval.conditions == ["retrieval", "novel_initial", "novel_goal"]
    assert cfg.dataset.n_demos == 9
    # v0 experiments pin task v0 (the golden records), the v1 / v2 ones task v1 / v2
    version = next((v for v in ("v1", "v2") if experiment.startswith(f"two_phase_vs_tpgmm_{v}")), "v0")
    assert cfg.env.env_id == f"lfd_torch/PCBInsertion-{version}"
    assert cfg.env.task_kwargs.get("version", "v0") == version
    if experiment in ("two_phase_vs_tpgmm", "two_phase_vs_tpgmm_v1", "two_phase_vs_tpgmm_v2"):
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
    for experiment in ("two_phase_vs_tpgmm", "sac_peg"):
        for option, target in (("slurm", "SlurmLauncher"), ("ray_cluster", "RayLauncher")):
            cfg = _compose([f"experiment={experiment}", f"launcher={option}"], return_hydra=True)
            assert cfg.hydra.launcher._target_.endswith(target)  # the command line wins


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


# ---------------------------------------------------------------- values checked up front (issue 9, item 11)
BAD_VALUES = [
    ("eval.conditions=[retreival]", "eval.conditions", "retreival"),  # a typo: silently dropped before
    ("eval.conditions=[]", "eval.conditions", "at least one"),
    ("eval.conditions=[retrieval,retrieval]", "eval.conditions", "twice"),
    ("eval.n_novel_initial=-3", "eval.n_novel_initial", "-3"),
    ("eval.n_novel_goal=-1", "eval.n_novel_goal", "-1"),
    ("eval.n_retrieval=0", "eval.n_retrieval", "0"),
    ("eval.goal_offset_xy=-0.01", "eval.goal_offset_xy", "-0.01"),
    ("seed=-1", "seed", "-1"),
    ("dataset.n_demos=0", "dataset.n_demos", "0"),
    ("dataset.fps=0", "dataset.fps", "0"),
    ("env.policy_rate=0", "env.policy_rate", "0"),
    ("env.max_episode_time=-1", "env.max_episode_time", "-1"),
    ("runtime.torch_threads=0", "runtime.torch_threads", "0"),
    ("method.params.band.beta=-1", "method.params.band.beta", "-1"),
    ("method.params.band.patience=0", "method.params.band.patience", "0"),
    ("method.params.tracking.threshold=0", "method.params.tracking.threshold", "0"),
    ("method.params.approach.k=0", "method.params.approach.k", "0"),
    ("method.params.wrench.ks=[]", "method.params.wrench.ks", "at least one"),
    ("method.params.approach.criterion=bicc", "method.params.approach.criterion", "bicc"),
    ("method.params.k_pos_assembling=-5", "method.params.k_pos_assembling", "-5"),
]


@pytest.mark.parametrize("override, key, detail", BAD_VALUES, ids=[b[0] for b in BAD_VALUES])
def test_bad_values_are_named_by_the_validation(override, key, detail):
    """Each composes (the types are right) and the validation that opens every run names the key."""
    cfg = _compose([override])
    with pytest.raises(ValueError) as ei:
        validate_config(cfg)
    msg = str(ei.value)
    assert msg.startswith(key + " ") or msg.startswith(key + ":"), msg
    assert detail in msg, msg


def test_k_selection_criterion_is_a_method_param():
    """``criterion`` of every selected K is a config value (default "bic", the paper's), set from Hydra."""
    from lfd_torch.policies import make_policy

    default = _compose(["method=two_phase"]).method.params
    assert {default[m].criterion for m in ("approach", "assembly", "orientation", "wrench")} == {"bic"}
    assert _compose(["method=tpgmm_bic"]).method.params.criterion == "bic"
    cfg = _compose(
        [
            "method=two_phase",
            "method.params.approach.criterion=heldout",
            "method.params.assembly.criterion=aic",
        ]
    )
    validate_config(cfg)
    pol = make_policy("two_phase", **OmegaConf.to_container(cfg.method.params, resolve=True))
    assert (pol.config.approach.criterion, pol.config.assembly.criterion) == ("heldout", "aic")
    assert pol.config.orientation.criterion == "bic" and pol.config.approach.ks == list(range(1, 13))
    base = _compose(["method=tpgmm_bic", "method.params.criterion=heldout"])
    validate_config(base)
    pol = make_policy("tpgmm_bic", **OmegaConf.to_container(base.method.params, resolve=True))
    assert pol.config.criterion == "heldout" and pol.config.k is None
    with pytest.raises(ValueError, match=r"^method\.params\.criterion must be one of"):
        validate_config(_compose(["method=tpgmm_bic", "method.params.criterion=loo"]))


@pytest.mark.parametrize("method", ["tpgmm_k8", "tpgmm_bic"])
def test_baseline_params_are_checked_too(method):
    with pytest.raises(ValueError, match=r"^method\.params\.band\.beta "):
        validate_config(_compose([f"method={method}", "method.params.band.beta=0"]))
    with pytest.raises(ValueError, match=r"^method\.params\.n_points "):
        validate_config(_compose([f"method={method}", "method.params.n_points=1"]))


def test_novel_counts_may_be_zero_when_the_condition_is_not_run():
    validate_config(
        _compose(["eval.conditions=[retrieval]", "eval.n_novel_initial=0", "eval.n_novel_goal=0"])
    )
    with pytest.raises(ValueError, match=r"^eval\.n_novel_goal .*novel_goal"):
        validate_config(_compose(["eval.conditions=[novel_goal]", "eval.n_novel_goal=0"]))


def test_cli_refuses_a_bad_value_before_recording_demonstrations(run_cli, tiny_replay, tmp_path):
    """experiments/run.py exits non-zero, names the key, and writes nothing but Hydra's own files."""
    overrides = [o for o in tiny_replay if not o.startswith("eval.conditions=")]
    with pytest.raises(AssertionError, match=r"run\.py failed \(1\)") as ei:
        run_cli(*overrides, "eval.conditions=[retreival]", timeout=300)
    assert "eval.conditions" in str(ei.value) and "retreival" in str(ei.value)
    written = [
        p.relative_to(tmp_path / "out")
        for p in (tmp_path / "out").rglob("*")
        if p.is_file() and ".hydra" not in p.parts and p.suffix != ".log"
    ]
    assert written == [], written


@given(
    condition=st.text(min_size=1, max_size=12).filter(lambda c: c not in CONDITIONS),
    negative=st.integers(max_value=-1),
)
@settings(max_examples=25, deadline=None)
def test_any_unknown_condition_or_negative_count_is_named(condition, negative):
    base = _compose_cached()
    bad_condition = OmegaConf.merge(base, {"eval": {"conditions": ["retrieval", condition]}})
    with pytest.raises(ValueError, match=r"^eval\.conditions has unknown condition"):
        validate_config(bad_condition)
    for key in ("seed", "eval.n_novel_initial", "eval.n_novel_goal", "eval.novel_seed"):
        cfg = copy.deepcopy(base)
        OmegaConf.update(cfg, key, negative)
        with pytest.raises(ValueError, match=rf"^{re.escape(key)} must be >= "):
            validate_config(cfg)
    assert base.seed == 0 and base.eval.n_novel_initial == _compose_cached().eval.n_novel_initial


@functools.cache
def _compose_cached():
    return _compose()
