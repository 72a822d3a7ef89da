"""One run end to end (demonstrator -> LeRobot on disk -> fit -> rollouts -> results), and resuming."""

from __future__ import annotations

import json

import pytest
from hydra import compose, initialize_config_module
from replay_policy import ReplayPolicy

import lfd_torch.eval  # noqa: F401
from lfd_torch.eval.pipeline import run_experiment

TINY = [
    "method=custom",
    "method.name=replay",
    "method.target=replay_policy.ReplayPolicy",
    "dataset.n_demos=2",
    "eval=quick",
    "eval.n_retrieval=1",
    "eval.n_novel_initial=2",
    "eval.n_novel_goal=1",
    "eval.progress=false",
    "eval.plot_episodes=1",
]


def _cfg(extra=()):
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        return compose("config", overrides=[*TINY, *extra])


class _Interrupting(ReplayPolicy):
    plans = 0
    interrupt_at: int | None = None

    def plan(self, frames):
        type(self).plans += 1
        if self.interrupt_at is not None and type(self).plans == self.interrupt_at:
            raise KeyboardInterrupt
        return super().plan(frames)


def test_run_writes_results_dataset_and_plots(tmp_path):
    res = run_experiment(_cfg(), tmp_path)
    d = json.loads((tmp_path / "results.json").read_text())
    assert d["complete"] and d["method"] == "replay" and d["seed"] == 0
    assert d["config"]["eval"]["n_novel_initial"] == 2 and d["provenance"]["package_version"]
    assert [e["condition"] for e in d["episodes"]] == [
        "retrieval",
        "novel_initial",
        "novel_initial",
        "novel_goal",
    ]
    assert all(e["success"] for e in d["episodes"]), [e["failure_reason"] for e in d["episodes"]]
    assert (tmp_path / "dataset" / "meta" / "info.json").exists()  # went through disk
    assert d["dataset"]["n_demos"] == 2
    for cond in ("retrieval", "novel_initial", "novel_goal"):
        assert (tmp_path / f"trajectories_{cond}.png").stat().st_size > 10_000
    assert "component_views" in d["extensions"]["notes"][0]  # replay exposes no Gaussians
    assert (tmp_path / "resolved_config.yaml").exists() and (tmp_path / "table.md").exists()
    assert {"record_s", "lerobot_io_s", "learn_s", "rollout_s", "total_s"} <= set(res.timing)


def test_interrupted_run_resumes_only_what_did_not_finish(tmp_path):
    cfg = _cfg(["eval.plots=false"])
    _Interrupting.plans, _Interrupting.interrupt_at = 0, 3  # dies planning the 3rd episode
    with pytest.raises(KeyboardInterrupt):
        run_experiment(cfg, tmp_path, method_factory=lambda c: _Interrupting())
    partial = (tmp_path / "episodes.partial.jsonl").read_text().splitlines()
    assert len(partial) == 2
    assert not json.loads((tmp_path / "results.json").read_text())["complete"]
    _Interrupting.plans, _Interrupting.interrupt_at = 0, None
    res = run_experiment(cfg, tmp_path, method_factory=lambda c: _Interrupting())
    assert _Interrupting.plans == 2  # only the 2 missing episodes were rolled out
    assert res.complete and len(res.episodes) == 4 and "record_s" not in res.timing  # dataset reused
    # a complete run is skipped as a whole
    _Interrupting.plans = 0
    again = run_experiment(cfg, tmp_path, method_factory=lambda c: _Interrupting())
    assert _Interrupting.plans == 0 and again.extensions.get("skipped_as_complete")
    # a changed config reruns
    cfg2 = _cfg(["eval.plots=false", "eval.n_novel_goal=2"])
    res2 = run_experiment(cfg2, tmp_path, method_factory=lambda c: _Interrupting())
    assert _Interrupting.plans == 5 and len(res2.episodes) == 5


def test_dataset_hold_after_success_records_the_press(tmp_path):
    """``dataset.hold_after_success`` reaches the demonstrator: the demos go on past the seated step
    (the teacher's press), and the cached set is not reused across the two settings."""
    from lfd_torch.eval.pipeline import load_demonstrations

    lengths = {}
    for hold in (False, True):
        cfg = _cfg(["dataset.n_demos=1", f"dataset.hold_after_success={str(hold).lower()}"])
        demos, info, _ = load_demonstrations(cfg, tmp_path)  # same run dir: the stamp must tell them apart
        assert info["n_demos"] == 1
        lengths[hold] = len(demos[0])
    assert lengths[True] > lengths[False] + 20


def test_run_of_a_method_that_trains_without_demonstrations(tmp_path):
    """A non-LfD method through the same run: no dataset, env from its requirements, the training
    records first (stage "train", in order), then the evaluation; the learning curve is plotted."""
    cfg = _cfg(
        [
            "method.name=delta_down",
            "method.target=delta_method.DeltaDown",
            "+method.params.n_steps=8",
            "dataset.source=none",
            "budget.episodes=3",
            "eval.conditions=[novel_initial]",
            "eval.n_novel_initial=2",
            "+eval.condition_params.novel_initial={n_novel_initial:1}",  # per-condition settings win
            "env.settle_time=0.05",
        ]
    )
    res = run_experiment(cfg, tmp_path)
    d = json.loads((tmp_path / "results.json").read_text())
    assert d["dataset"] == {"source": "none"} and not (tmp_path / "dataset").exists()
    stages = [(e["stage"], e["condition"], e["episode"]) for e in d["episodes"]]
    assert stages == [("train", "train", 0), ("train", "train", 1), ("train", "train", 2)] + [
        ("eval", "novel_initial", 0)
    ]
    train = [e for e in d["episodes"] if e["stage"] == "train"]
    assert [e["metrics"]["commanded_steps"] for e in train] == [8.0, 4.0, 2.0]  # learned between episodes
    assert all(e["method"] == "delta_down" and e["n_steps"] > 0 for e in d["episodes"])
    assert (tmp_path / "learning_curve.png").stat().st_size > 10_000
    assert (tmp_path / "trajectories_novel_initial.png").exists()  # executed paths, no plan
    logged = [json.loads(x)["record"] for x in (tmp_path / "episodes.partial.jsonl").read_text().splitlines()]
    assert [e["stage"] for e in logged] == ["train"] * 3 + ["eval"]  # each as it came
    assert "learn_s" in res.timing
