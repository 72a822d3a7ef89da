"""``benchmarks/bench_policy_loop.py`` compares trees on one pinned task: its worker composes the
config with an explicit ``env=`` (the default comparison env is PCB v0, which e21a5ef's default
config also ran), so the before / after rows are the same episodes whatever ``conf/config.yaml``'s
default env is (it moved from v0 to v1 after e21a5ef)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_policy_loop.py"
_spec = importlib.util.spec_from_file_location("bench_policy_loop", BENCH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def test_benchmark_worker_pins_the_task_version_of_the_comparison() -> None:
    cfg = bench.compose_config(bench.DEFAULT_ENV, "two_phase", seed=0, period=0.0)
    assert cfg.env.env_id == "lfd_torch/PCBInsertion-v0"
    v2 = bench.compose_config("pcb_insertion_v2", "two_phase", seed=0, period=0.02)
    assert v2.env.env_id == "lfd_torch/PCBInsertion-v2"
    assert v2.method.params.band.query_period_s == 0.02
