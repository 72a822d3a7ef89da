"""Seed 004's trunk experiments through the one runner: teacher -> LeRobot dataset on disk -> the
attractor TP-GMM method -> rollouts in MuJoCo -> results.json and Fig. 2 / Fig. 3 plots."""

from __future__ import annotations

import json

import pytest
from hydra import compose, initialize_config_module

import lfd_torch.eval  # noqa: F401
from lfd_torch.eval.pipeline import run_experiment


def _cfg(experiment: str, method: str, extra=()):
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        return compose(
            "config",
            overrides=[
                f"experiment={experiment}",
                f"method={method}",
                "dataset.n_demos=3",
                "eval.n_retrieval=1",
                "eval.condition_params.trunk_novel.n_episodes=1",
                "eval.progress=false",
                "eval.plot_episodes=1",
                *extra,
            ],
        )


@pytest.mark.slow
@pytest.mark.parametrize("method", ["trunk_quaternion", "trunk_tangent"])
def test_point_to_point_run_writes_results_and_fig2(tmp_path, method):
    run_experiment(_cfg("trunk_point_to_point_quick", method), tmp_path)
    d = json.loads((tmp_path / "results.json").read_text())
    assert d["complete"] and d["method"] == method
    assert [e["condition"] for e in d["episodes"]] == ["trunk_retrieval", "trunk_novel"]
    assert (tmp_path / "dataset" / "meta" / "info.json").exists()  # demonstrations went through disk
    for e in d["episodes"]:
        assert e["metrics"]["final_position_error"] < 0.05, e["failure_reason"]
        assert e["failure_reason"] in ("none", "goal_not_reached")
    ext = d["extensions"]["method"]
    assert ext["damping_ratio_position"] == pytest.approx(1.118, abs=1e-3)
    assert ext["damping_ratio_orientation"] == pytest.approx(0.791, abs=1e-3)
    for cond in ("trunk_retrieval", "trunk_novel"):
        assert (tmp_path / f"fig2_{cond}.png").stat().st_size > 10_000
    assert (tmp_path / "gaussians.png").exists()


@pytest.mark.slow
def test_tracking_run_writes_results_and_fig3(tmp_path):
    run_experiment(
        _cfg(
            "trunk_tracking_quick",
            "trunk_track_quaternion",
            ["env.max_episode_time=3.0", "+env.task_kwargs.track_duration=3.0"],
        ),
        tmp_path,
    )
    d = json.loads((tmp_path / "results.json").read_text())
    assert d["complete"]
    for e in d["episodes"]:
        assert e["metrics"]["mean_position_error"] < 0.1
    assert (tmp_path / "fig3_trunk_novel.png").stat().st_size > 10_000
    assert (tmp_path / "tracking_error_trunk_novel.png").exists()
