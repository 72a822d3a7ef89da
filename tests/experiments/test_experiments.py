"""Every experiment config composes and a fast variant of it runs to completion (all its methods,
every condition, one episode each -- for the peg experiments: two training episodes, one evaluation
episode per angle), then ``compare`` aggregates the runs. The quick experiments through the command
line (the README's main jobs) are slow tests."""

from __future__ import annotations

import json
import time
from importlib import resources

import pytest
from hydra import compose, initialize_config_module

import lfd_torch.eval  # noqa: F401
from lfd_torch.eval.compare import compare_dir
from lfd_torch.eval.pipeline import run_experiment

EXPERIMENTS = sorted(
    p.name.removesuffix(".yaml")
    for p in resources.files("lfd_torch.conf").joinpath("experiment").iterdir()
    if p.name.endswith(".yaml")
)
#: in the default run: every method of the quick experiments, the full ones' first method (the rest slow)
FAST_DEFAULT = {
    "two_phase_vs_tpgmm_quick": ("two_phase", "tpgmm_k8", "tpgmm_k13", "tpgmm_bic"),
    "two_phase_vs_tpgmm": ("two_phase",),
    "sac_peg_quick": ("sac", "impedance"),
    "sac_peg": ("sac",),
    "ddpg_snap_fit_quick": ("ddpg",),
    "ddpg_snap_fit": ("ddpg",),
    "ddpg_snap_fit_td3": ("ddpg_td3",),
    "ddpg_snap_fit_demo": ("ddpg_demo",),
    "sac_gp_peg_quick": ("sac_gp",),
    "sac_gp_peg_quick_variants": ("sac_gp_critic",),
    "corrections_insert_rotate_quick": ("corrections",),
    "corrections_tpgmm_insert_rotate_quick": ("tpgmm_corrections",),
    "corrections_tpgmm_tight": ("tpgmm_corrections_precise",),
    "trunk_point_to_point_quick": ("trunk_quaternion",),
}
#: experiments on the peg-in-hole (seed 003): no demonstrations, a training stage, the angle grid
PEG = (
    "sac_peg",
    "sac_peg_quick",
    "sac_peg_scaled",
    "sac_gp_peg",
    "sac_gp_peg_quick",
    "sac_gp_peg_quick_variants",
)
#: the SAC-family methods (a training stage with periodic evaluation)
SAC_METHODS = ("sac", "sac_scaled", "sac_gp", "sac_gp_scaled", "sac_gp_critic")
#: seed 001's corrections experiments: demonstrations recorded by the run, a correction loop, one start
CORR = ("corrections_insert_rotate", "corrections_insert_rotate_quick", "corrections_sensitivity")
CORR_FAST = [
    "dataset.n_demos=3",
    "budget.episodes=2",
    "eval.condition_params.insert_rotate_start.n_episodes=1",
    "eval.progress=false",
    "eval.plot_episodes=1",
]
#: seed 001's TP-GMM extension: as CORR, plus the novel receptacle poses
CORR_TP = (
    "corrections_tpgmm_insert_rotate",
    "corrections_tpgmm_insert_rotate_quick",
    "corrections_tpgmm_tight",
)
CORR_TP_FAST = [*CORR_FAST, "eval.condition_params.insert_rotate_novel_target.n_episodes=1"]
#: seed 004's trunk experiments: the trunk's own teacher, retrieval and new situations
TRUNK = ("trunk_point_to_point", "trunk_point_to_point_quick", "trunk_tracking", "trunk_tracking_quick")
TRUNK_FAST = [
    "dataset.n_demos=3",
    "eval.n_retrieval=1",
    "eval.condition_params.trunk_novel.n_episodes=1",
    "eval.progress=false",
    "eval.plot_episodes=1",
]
#: the fast peg variant: 4-step episodes, 2 training episodes with 2 updates each, 0 and 6 deg
PEG_FAST = [
    "env.max_episode_time=2.0",
    "budget.episodes=2",
    "eval.condition_params.angular_error.angles_deg=[0,6]",
    "eval.condition_params.angular_error.episodes_per_angle=1",
    "eval.periodic.every=1",
    "eval.periodic.params.n_episodes=1",
    "eval.progress=false",
    "eval.plot_episodes=1",
]
#: experiments on the snap-fit (seed 002): no demonstrations, DDPG training, its two conditions
SNAP = ("ddpg_snap_fit", "ddpg_snap_fit_quick", "ddpg_snap_fit_td3", "ddpg_snap_fit_demo")
#: the fast snap-fit variant: 4-step episodes, 2 training episodes (parameter noise in the second)
SNAP_FAST = [
    "env.max_episode_time=2.0",
    "budget.episodes=2",
    "method.params.config.learning_starts=4",
    "method.params.config.batch_size=4",
    "method.params.config.switch_max_episodes=1",
    "method.params.config.progress=false",
    "eval.condition_params.snap_start.n_episodes=1",
    "eval.condition_params.snap_positions.episodes_per_position=1",
    "eval.periodic.every=1",
    "eval.periodic.params.n_episodes=1",
    "eval.progress=false",
    "eval.plot_episodes=1",
]
SAC_FAST = [
    "method.params.config.gradient_steps=2",
    "method.params.config.learning_starts=4",
    "method.params.config.batch_size=4",
    "method.params.config.progress=false",
]


def _methods(experiment: str) -> list[str]:
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        cfg = compose("config", overrides=[f"experiment={experiment}"], return_hydra_config=True)
    return str(cfg.hydra.sweeper.params.method).split(",")


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    """3 demonstrations as a LeRobot dataset, shared by the runs (each run reads it from disk)."""
    from lfd_torch.sim import record_demonstrations

    root = tmp_path_factory.mktemp("lerobot") / "pcb3"
    record_demonstrations("pcb_insertion", 3, seed=0, progress=False).to_lerobot(root)
    return root


def _fast(experiment: str, method: str, dataset) -> object:
    for family, fast in ((CORR, CORR_FAST), (CORR_TP, CORR_TP_FAST), (TRUNK, TRUNK_FAST)):
        if experiment in family:
            with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
                return compose("config", overrides=[f"experiment={experiment}", f"method={method}", *fast])
    if experiment in SNAP:
        demo = ["method.params.config.demo_episodes=2"] if method == "ddpg_demo" else []
        with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
            return compose(
                "config", overrides=[f"experiment={experiment}", f"method={method}", *SNAP_FAST, *demo]
            )
    if experiment in PEG:
        overrides = [f"experiment={experiment}", f"method={method}", *PEG_FAST]
        overrides += SAC_FAST if method in SAC_METHODS else []
        with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
            return compose("config", overrides=overrides)
    overrides = [
        f"experiment={experiment}",
        f"method={method}",
        "dataset=lerobot",
        f"dataset.path={dataset}",
        "dataset.n_demos=3",
        "eval.n_retrieval=1",
        "eval.n_novel_initial=1",
        "eval.n_novel_goal=1",
        "eval.progress=false",
        "eval.plot_episodes=1",
    ]
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        return compose("config", overrides=overrides)


CASES = [
    pytest.param(
        e, m, marks=() if m in FAST_DEFAULT.get(e, ("two_phase",)) else pytest.mark.slow, id=f"{e}-{m}"
    )
    for e in EXPERIMENTS
    for m in _methods(e)
]


def _check_peg_run(res, method: str, out) -> None:
    """A fast peg run: SAC's training and periodic evaluation records, both methods' angle grid."""
    from lfd_torch.eval.results import EpisodeRecord, load_results

    train = [e for e in res.episodes if e.stage == "train"]
    periodic = [e for e in res.episodes if e.stage == "eval" and "train_episodes" in e.extras]
    final = [e for e in res.episodes if e.stage == "eval" and "train_episodes" not in e.extras]
    assert [e.extras["angle_deg"] for e in final] == [0.0, 6.0]
    assert all(e.condition == "angular_error" and e.n_steps > 0 for e in final)
    for e in final:
        assert abs(e.extras["lateral"][0]) <= 1e-4 and abs(e.extras["lateral"][1]) <= 1e-4
    if method in SAC_METHODS:
        assert [e.episode for e in train] == [0, 1] and all(e.condition == "train" for e in train)
        # evaluated after each of the 2 training episodes (eval.periodic.every=1), through run_episode
        assert [e.extras["train_episodes"] for e in periodic] == [1, 2]
        assert all(e.condition == "peg_start@training" for e in periodic)
        assert (out / "checkpoints" / "last.pt").exists() and (out / "logs" / "progress.csv").exists()
        assert any(p.name.startswith("events.out.tfevents") for p in (out / "logs").iterdir())
        assert (out / "critic_losses.png").exists() and (out / "learning_curve.png").exists()
        assert res.extensions["method"]["sac_update_rounds"]["q1_loss"]
    else:
        assert not train and not periodic
    assert (out / "episode_traces.png").exists()
    # results.json is schema 2 and every record reads back
    data = load_results(out / "results.json")
    assert data["schema_version"] == 2 and data["complete"]
    assert [EpisodeRecord.from_dict(e).as_dict() for e in data["episodes"]] == data["episodes"]


@pytest.mark.parametrize("experiment, method", CASES)
def test_fast_variant_runs_to_completion(experiment, method, request, tmp_path):
    # the PCB experiments read a small recorded dataset; the peg ones have no demonstrations
    dataset = (
        None
        if experiment in PEG + SNAP + CORR + CORR_TP + TRUNK
        else request.getfixturevalue("small_dataset")
    )
    cfg = _fast(experiment, method, dataset)
    if experiment in SNAP:
        out = tmp_path / experiment / method / "seed_0"
        res = run_experiment(cfg, out)
        assert res.complete and res.method == method and res.experiment == experiment
        train = [e for e in res.episodes if e.stage == "train"]
        final = [e for e in res.episodes if e.stage == "eval" and "train_episodes" not in e.extras]
        assert [e.metrics["param_noise"] for e in train] == [0.0, 1.0]  # the switch fired after episode 1
        assert [e.condition for e in final] == ["snap_start"] + ["snap_positions"] * 3
        assert res.extensions["method"]["ddpg_switch_episode"] == 1
        assert (out / "checkpoints" / "last.pt").exists() and (out / "exploration.png").exists()
        if method == "ddpg_demo":  # the teacher's episodes were recorded before training
            assert res.extensions["method"]["ddpg_demo_stats"]["episodes"] == 2
        md, rows = compare_dir(tmp_path)
        assert {r.condition for r in rows} == {"snap_start"} | {
            f"snap_positions (position {j})" for j in (1, 2, 3)
        }
        return
    if experiment in PEG:
        out = tmp_path / experiment / method / "seed_0"
        res = run_experiment(cfg, out)
        assert res.complete and res.method == method and res.experiment == experiment
        _check_peg_run(res, method, out)
        md, rows = compare_dir(tmp_path)
        assert {(r.method, r.condition) for r in rows} == {
            (method, "angular_error (0 deg)"),
            (method, "angular_error (6 deg)"),
        }
        assert ("Evaluation during training" in md) == (method in SAC_METHODS)
        return
    if experiment in CORR + CORR_TP + TRUNK:
        out = tmp_path / experiment / method / "seed_0"
        res = run_experiment(cfg, out)
        assert res.complete and res.method == method and res.experiment == experiment
        final = [e for e in res.episodes if e.stage == "eval"]
        conditions = (
            ["insert_rotate_start"]
            if experiment in CORR
            else ["insert_rotate_start", "insert_rotate_novel_target"]
            if experiment in CORR_TP
            else ["trunk_retrieval", "trunk_novel"]
        )
        assert [e.condition for e in final] == conditions and all(e.n_steps > 0 for e in final)
        if experiment in CORR_TP:  # the novel pose moved the receptacle
            assert "target_yaw_deg" in final[-1].extras
        if experiment in CORR + CORR_TP:
            train = [e for e in res.episodes if e.stage == "train"]
            assert train and all("corrections_used" in e.metrics for e in train)
        md, rows = compare_dir(tmp_path)
        assert {r.condition for r in rows} == set(conditions)
        return
    out = tmp_path / experiment / method / "seed_0"
    res = run_experiment(cfg, out)
    assert res.complete and res.method == method and res.experiment == experiment
    assert [e.condition for e in res.episodes] == ["retrieval", "novel_initial", "novel_goal"]
    for e in res.episodes:
        assert e.failure_reason in (
            "none",
            "wrench_band",
            "excessive_force",
            "unexpected_collision",
            "not_seated",
            "timeout",
            "physics_instability",
            "plan_error",
        )
        assert e.stage == "eval" and e.metrics["generated_path_length"] > 0.05 and e.n_steps > 0
    assert (out / "gaussians.png").exists() and (out / "trajectories_retrieval.png").exists()
    md, rows = compare_dir(tmp_path)
    assert {(r.method, r.condition) for r in rows} == {
        (method, c) for c in ("retrieval", "novel_initial", "novel_goal")
    }


@pytest.mark.slow
def test_quick_experiment_command_line(run_cli, tmp_path):
    """The README's main job: the quick sweep of all methods ends with the table and plots."""
    t0 = time.perf_counter()
    proc = run_cli("experiment=two_phase_vs_tpgmm_v2_quick", timeout=1800)
    wall = time.perf_counter() - t0
    sweep = tmp_path / "out" / "two_phase_vs_tpgmm_v2_quick" / "multirun"
    table = (sweep / "comparison.md").read_text()
    for m in ("two_phase", "tpgmm_k8", "tpgmm_k13", "tpgmm_bic"):
        (path,) = (sweep / m / "seed_0").rglob("results.json")
        res = json.loads(path.read_text())
        assert res["complete"] and len(res["episodes"]) == 9 + 5 + 5
        assert (path.parent / "trajectories_novel_initial.png").exists()
        assert (path.parent / "gaussians.png").exists()
        assert f"| {m} | retrieval | 1 | 9 |" in table
    assert "| two_phase | retrieval |" in proc.stdout  # printed at the end
    print(f"quick experiment: {wall:.0f} s")


#: per-episode wall-clock figures (differ between any two runs); everything else must be identical
_TIMING_EXTRAS = ("wall_time_s", "act_time_s", "reset_time_s")


def _records_without_timing(path) -> list[dict]:
    out = []
    for e in json.loads(path.read_text())["episodes"]:
        e = dict(e)
        e["extras"] = {k: v for k, v in e["extras"].items() if k not in _TIMING_EXTRAS}
        out.append(e)
    return out


def test_killed_sac_experiment_resumes_to_the_records_of_an_uninterrupted_run(tmp_path):
    """A SAC job of the experiment killed (SIGKILL) between checkpoints, then started again with the
    same command, ends with the same results.json records as a job that ran through."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    from lfd_torch.rl.checkpoint import load_checkpoint

    job = Path(__file__).parent / "sac_peg_job.py"
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")

    def start(out):
        return subprocess.Popen(
            [sys.executable, str(job), str(out)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

    full = start(tmp_path / "full")
    killed = start(tmp_path / "killed")
    ck = tmp_path / "killed" / "checkpoints" / "last.pt"
    n_at_kill = 0
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and killed.poll() is None:
        if ck.exists():
            n_at_kill = len(json.loads(load_checkpoint(ck)["agent"]["records"]))
            if n_at_kill >= 1:
                break
        time.sleep(0.02)
    assert killed.poll() is None, "the job ended before it could be killed: " + killed.stderr.read()[-2000:]
    os.kill(killed.pid, signal.SIGKILL)
    killed.wait()
    assert 1 <= n_at_kill < 4
    partial = (tmp_path / "killed" / "episodes.partial.jsonl").read_text().splitlines()
    assert partial and not (tmp_path / "killed" / "table.md").exists()
    again = start(tmp_path / "killed")
    _, err = again.communicate(timeout=600)
    assert again.returncode == 0, err[-3000:]
    _, err = full.communicate(timeout=600)
    assert full.returncode == 0, err[-3000:]
    rec_full = _records_without_timing(tmp_path / "full" / "results.json")
    rec_res = _records_without_timing(tmp_path / "killed" / "results.json")
    assert [e["stage"] for e in rec_full].count("train") == 4
    assert sum("train_episodes" in e["extras"] for e in rec_full) == 2  # after 2 and 4 episodes
    assert rec_res == rec_full
    # the resumed job kept the first part's CSV log and wrote the rest beside it
    logs = sorted(p.name for p in (tmp_path / "killed" / "logs").glob("progress*.csv"))
    assert logs[0] == "progress.csv" and len(logs) == 2 and logs[1].startswith("progress_from_episode_")


@pytest.mark.slow
def test_sac_peg_quick_command_line(run_cli, tmp_path):
    """The README's RL job: SAC and the impedance baseline over 2 seeds, the table per angle, the
    learning curves and each run's plots."""
    from lfd_torch.eval.results import EpisodeRecord

    t0 = time.perf_counter()
    proc = run_cli("experiment=sac_peg_quick", timeout=1800)
    wall = time.perf_counter() - t0
    sweep = tmp_path / "out" / "sac_peg_quick" / "multirun"
    table = (sweep / "comparison.md").read_text()
    for m in ("sac", "impedance"):
        for seed in (0, 1):
            (path,) = (sweep / m / f"seed_{seed}").rglob("results.json")
            res = json.loads(path.read_text())
            assert res["schema_version"] == 2 and res["complete"]
            recs = [EpisodeRecord.from_dict(e) for e in res["episodes"]]
            final = [r for r in recs if r.stage == "eval" and "train_episodes" not in r.extras]
            assert [r.extras["angle_deg"] for r in final] == [0.0, 3.0, 6.0, 0.0, 3.0, 6.0]
            assert sum(r.stage == "train" for r in recs) == (12 if m == "sac" else 0)
            assert (path.parent / "episode_traces.png").exists()
            if m == "sac":
                assert (path.parent / "critic_losses.png").exists()
        for a in (0, 3, 6):
            assert f"| {m} | angular_error ({a} deg) | 2 | 4 |" in table
    assert (sweep / "learning_curves.png").exists() and "Training" in table
    assert "| sac | angular_error (0 deg) |" in proc.stdout  # printed at the end
    print(f"sac_peg_quick: {wall:.0f} s")
