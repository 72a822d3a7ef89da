"""The peg-in-hole's evaluation conditions in the registry (seed 003: success against the initial
angular error) and the compare step's per-group rows and evaluation-during-training table."""

from __future__ import annotations

import math

import pytest

from lfd_torch.eval.compare import periodic_markdown, summarize, summarize_periodic, to_markdown
from lfd_torch.eval.conditions import make_episode_specs, registered_conditions
from lfd_torch.eval.config import EvalConfig, PeriodicEvalConfig


def _specs(**params):
    return make_episode_specs("angular_error", env=None, run_seed=3, novel_seed=100_000, **params)


def test_angular_error_grid_with_lateral_start_noise():
    assert {"angular_error", "peg_start"} <= set(registered_conditions())
    specs = _specs(angles_deg=[0, 2, 6], episodes_per_angle=4, lateral_error=1e-4)
    assert len(specs) == 12 and [s.episode for s in specs] == list(range(12))
    # interleaved: the first episodes cover every angle
    assert [s.options["initial_error"]["angle_deg"] for s in specs[:3]] == [0.0, 2.0, 6.0]
    assert sorted(s.description["angle_deg"] for s in specs) == [0.0] * 4 + [2.0] * 4 + [6.0] * 4
    for s in specs:
        err = s.options["initial_error"]
        assert math.hypot(*err["lateral"]) <= 1e-4 and 0.0 <= err["axis_deg"] < 360.0
        assert s.description["group"] == f"{err['angle_deg']:g} deg" and s.condition == "angular_error"
    assert len({s.seed for s in specs}) == 12  # every episode its own reset seed
    # the same episodes for every method of a run seed; other seeds differ
    assert _specs(angles_deg=[0, 2, 6], episodes_per_angle=4) == specs
    other = make_episode_specs(
        "angular_error", env=None, run_seed=4, angles_deg=[0, 2, 6], episodes_per_angle=4
    )
    assert other[0].options != specs[0].options
    # defaults: 0..6 deg, 20 per angle (the full experiment)
    assert len(_specs()) == 7 * 20


@pytest.mark.parametrize(
    "params, match",
    [
        ({"angles_deg": [0, -1]}, "angles_deg"),
        ({"angles_deg": []}, "angles_deg"),
        ({"episodes_per_angle": 0}, "episodes_per_angle"),
        ({"lateral_error": -1e-4}, "lateral_error"),
    ],
)
def test_angular_error_rejects_bad_settings(params, match):
    with pytest.raises(ValueError, match=match):
        _specs(**params)


def test_peg_start_and_periodic_config():
    specs = make_episode_specs("peg_start", env=None, run_seed=0, n_episodes=3)
    assert [s.episode for s in specs] == [0, 1, 2] and all(not s.options for s in specs)
    with pytest.raises(ValueError, match="n_episodes"):
        make_episode_specs("peg_start", env=None, run_seed=0, n_episodes=0)
    with pytest.raises(ValueError, match="eval.periodic.condition"):
        PeriodicEvalConfig(condition="peg_strat")
    with pytest.raises(ValueError, match="eval.periodic.every"):
        PeriodicEvalConfig(condition="peg_start", every=0)
    assert EvalConfig(conditions=["angular_error"]).periodic.condition is None


def _rec(method, seed, ep, ok, condition="angular_error", **extras):
    return {
        "method": method, "condition": condition, "seed": seed, "episode": ep, "stage": "eval",
        "success": ok, "failure_reason": "none" if ok else "timeout", "return": 1.0 if ok else -1.0,
        "n_steps": 3, "executed_path_length": 0.03, "duration_s": 1.0, "peak_force": 10.0,
        "metrics": {}, "extras": extras, "_complete": True,
    }  # fmt: skip


def test_compare_rows_per_group_and_periodic_table():
    eps = [
        _rec("sac", 0, 0, True, group="0 deg"),
        _rec("sac", 0, 1, False, group="6 deg"),
        _rec("sac", 0, 2, True, group="0 deg"),
        _rec("sac", 0, 3, True, group="6 deg"),
        _rec("sac", 1, 0, True, group="0 deg"),
        _rec("sac", 1, 1, True, group="6 deg"),
        _rec("sac", 0, 20, False, condition="peg_start@training", train_episodes=10),
        _rec("sac", 1, 20, True, condition="peg_start@training", train_episodes=10),
        _rec("sac", 0, 40, True, condition="peg_start@training", train_episodes=20),
    ]
    rows = summarize(eps)
    # one row per angle, in the order written; the periodic records are not in this table
    assert [r.condition for r in rows] == ["angular_error (0 deg)", "angular_error (6 deg)"]
    six = rows[1]
    assert (six.n_seeds, six.n_episodes, six.n_success) == (2, 3, 2)
    assert six.success_mean == pytest.approx(0.75) and six.success_std == pytest.approx(math.sqrt(0.125))
    md = to_markdown(rows)
    assert "paper success" not in md  # no paper numbers for these rows
    per = summarize_periodic(eps)
    assert [(r["train_episodes"], r["seeds"], r["episodes"]) for r in per] == [(10, 2, 2), (20, 1, 1)]
    assert per[0]["success"][0] == pytest.approx(0.5)
    assert "| sac | peg_start@training | 10 | 2 | 2 | 50.0% ± 70.7 |" in periodic_markdown(per)
