"""The configs live at the top level (conf/) and ship as ``lfd_torch.conf``: an experiment runs from a
non-editable install, outside the checkout."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

from setuptools import find_packages

ROOT = Path(__file__).resolve().parents[2]
EVAL_TESTS = ROOT / "tests" / "eval"


def test_package_list_matches_the_source_tree():
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert tool["package-dir"] == {"lfd_torch.conf": "conf"}
    found = set(find_packages(str(ROOT), include=["lfd_torch*"]))
    assert set(tool["packages"]) == found | {"lfd_torch.conf"}, "pyproject's package list is out of date"
    assert not (ROOT / "lfd_torch" / "conf").exists() and (ROOT / "conf" / "config.yaml").is_file()


def test_experiment_runs_from_a_non_editable_install(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for name in ("lfd_torch", "conf"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    site = tmp_path / "site"
    pip = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--no-index"]
    proc = subprocess.run(
        [*pip, "--target", str(site), str(src)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (site / "lfd_torch" / "conf" / "experiment" / "two_phase_vs_tpgmm_quick.yaml").is_file()
    shutil.rmtree(src)  # nothing of the source tree is left to fall back on

    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(EVAL_TESTS)])  # the test-only replay method
    env.setdefault("HF_HUB_OFFLINE", "1")
    where = subprocess.run(
        [
            sys.executable,
            "-c",
            "import lfd_torch.conf as c, lfd_torch as m; print(m.__file__); print(c.__file__)",
        ],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert where.returncode == 0, where.stderr[-3000:]
    assert all(line.startswith(str(site)) for line in where.stdout.split()), where.stdout
    overrides = [
        "method=custom",
        "method.name=replay",
        "method.target=replay_policy.ReplayPolicy",
        "dataset.n_demos=1",
        "eval.conditions=[retrieval]",
        "eval.n_retrieval=1",
        "eval.progress=false",
        "eval.plots=false",
        f"paths.output_root={work / 'out'}",
    ]
    proc = subprocess.run(
        [sys.executable, "-m", "lfd_torch.eval.cli", *overrides],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    (path,) = (work / "out").rglob("results.json")
    res = json.loads(path.read_text())
    assert res["complete"] and res["schema_version"] == 2 and len(res["episodes"]) == 1
    assert res["provenance"]["git_revision"] is None  # the code ran from the install, not a checkout
