"""Helpers of the experiment tests: run experiments/run.py in a subprocess with the test policy."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EVAL_TESTS = ROOT / "tests" / "eval"
if str(EVAL_TESTS) not in sys.path:
    sys.path.insert(0, str(EVAL_TESTS))

#: the smallest run: one demonstration, one retrieval episode, test-only replay policy
TINY_REPLAY = [
    "method=custom",
    "method.name=replay",
    "method.target=replay_policy.ReplayPolicy",
    "dataset.n_demos=1",
    "eval.conditions=[retrieval]",
    "eval.n_retrieval=1",
    "eval.progress=false",
    "eval.plots=false",
]


@pytest.fixture
def tiny_replay() -> list[str]:
    return list(TINY_REPLAY)


@pytest.fixture
def run_cli(tmp_path):
    """``run_cli(*overrides, timeout=..., env=...)`` -> CompletedProcess of experiments/run.py in
    ``tmp_path``; ``env`` adds / replaces environment variables of the subprocess."""

    def run(
        *overrides: str,
        timeout: float = 300.0,
        cwd: Path | None = None,
        env: dict[str, str] | None = None,
    ) -> subprocess.CompletedProcess:
        extra = env or {}
        env = {**os.environ, **extra}
        env["PYTHONPATH"] = os.pathsep.join([str(EVAL_TESTS), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        env.setdefault("HF_HUB_OFFLINE", "1")
        env["RAY_USAGE_STATS_ENABLED"] = "0"
        env["RAY_DEDUP_LOGS"] = "0"
        flags = [o for o in overrides if o.startswith("-")]
        rest = [o for o in overrides if not o.startswith("-")]
        cmd = [
            sys.executable,
            str(ROOT / "experiments" / "run.py"),
            *flags,
            f"paths.output_root={tmp_path / 'out'}",
            *rest,
        ]
        proc = subprocess.run(
            cmd, cwd=cwd or tmp_path, env=env, capture_output=True, text=True, timeout=timeout
        )
        if proc.returncode != 0:
            raise AssertionError(
                f"run.py failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-6000:]}"
            )
        return proc

    return run
