"""experiments/sac_gp_report.py: episodes to the criterion, the critic-loss read-out and Table 2 from
``results.json`` files (the committed sac_peg study and a hand-made run)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _module():
    spec = importlib.util.spec_from_file_location("sac_gp_report", ROOT / "experiments" / "sac_gp_report.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


def _run(method: str, seed: int, successes: list[bool], q1: list[float]) -> dict:
    train = [
        {
            "stage": "train",
            "condition": "train",
            "episode": i,
            "success": ok,
            "failure_reason": "none" if ok else "timeout",
            "return": 1.0 if ok else -1.0,
            "extras": {},
        }
        for i, ok in enumerate(successes)
    ]
    final = [
        {
            "stage": "eval",
            "condition": "angular_error",
            "episode": i,
            "success": i % 2 == 0,
            "extras": {"angle_deg": float(i % 3)},
        }
        for i in range(6)
    ]
    rounds = {"q1_loss": q1, "q2_loss": q1}
    return {
        "method": method,
        "seed": seed,
        "episodes": train + final,
        "timing": {"learn_s": 1.0, "periodic_eval_s": 0.0, "rollout_s": 2.0, "total_s": 3.0},
        "provenance": {"git_revision": "abc1234def", "git_dirty": False, "started_at": "t0"},
        "extensions": {"method": {"sac_update_rounds": rounds, "sac_config": {"gradient_steps": 50}}},
    }


def test_report_counts_criterion_critic_steps_and_table2(tmp_path: Path) -> None:
    mod = _module()
    study = tmp_path / "study"
    # seed 0: successes from episode 3 on -> the first 10-window with >= 9 successes ends at episode 12
    runs = {0: ([False] * 3 + [True] * 12, [5.0, 0.5, 0.009, 0.02]), 1: ([False] * 15, [5.0, 4.0])}
    for seed, (ok, q1) in runs.items():
        d = study / "m" / f"seed_{seed}"
        d.mkdir(parents=True)
        (d / "results.json").write_text(json.dumps(_run("m", seed, ok, q1)))
    md, data = mod.report([study])
    r0, r1 = data["runs"]["m/seed_0"], data["runs"]["m/seed_1"]
    assert r0["training"]["episodes_to_criterion"] == 12 and r1["training"]["episodes_to_criterion"] is None
    assert r0["training"]["outcomes"] == "TTT" + "S" * 12
    assert r0["critic"]["first_step_q1_le_0.01"] == 150 and r1["critic"]["first_step_q1_le_0.01"] is None
    assert r0["critic"]["q1_at_600"] is None and r0["critic"]["q1_min"] == 0.009
    # 2 seeds x 6 episodes at 0 / 1 / 2 deg, successes at even episode numbers (0, 2, 4)
    assert data["table2"]["m"] == {"0": [2, 4], "1": [2, 4], "2": [2, 4]}
    assert "| m | 0 | study | 12 |" in md and "| m | 1 | study | not reached |" in md


def test_report_on_the_committed_sac_peg_study_repeats_its_table() -> None:
    """The README's sac_peg table (impedance and SAC, 0-6 deg, 5 seeds x 20)."""
    mod = _module()
    _, data = mod.report([ROOT / "results" / "sac_peg"])
    t = data["table2"]
    assert [t["impedance"][str(a)][0] for a in range(7)] == [100, 100, 97, 85, 0, 0, 0]
    assert [t["sac"][str(a)][0] for a in range(7)] == [31, 21, 24, 11, 9, 6, 0]
    assert all(
        r["training"]["episodes_to_criterion"] is None
        for k, r in data["runs"].items()
        if k.startswith("sac/")
    )
