"""Every experiment config composes and a fast variant of it runs to completion (all its methods,
every condition, one episode each), then ``compare`` aggregates the runs. The full quick experiment
through the command line (the README's main job) is a slow test."""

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
#: in the default run: every method of the quick experiment, the full one's two_phase (the rest slow)
FAST_DEFAULT = {
    "two_phase_vs_tpgmm_quick": ("two_phase", "tpgmm_k8", "tpgmm_k13", "tpgmm_bic"),
    "two_phase_vs_tpgmm": ("two_phase",),
}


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


@pytest.mark.parametrize("experiment, method", CASES)
def test_fast_variant_runs_to_completion(experiment, method, small_dataset, tmp_path):
    cfg = _fast(experiment, method, small_dataset)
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
    proc = run_cli("experiment=two_phase_vs_tpgmm_quick", timeout=900)
    wall = time.perf_counter() - t0
    sweep = tmp_path / "out" / "two_phase_vs_tpgmm_quick" / "multirun"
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
