"""The ``lfd-data`` console script (run in-process through ``main``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lfd_torch.data import import_lerobot, synthetic_set
from lfd_torch.data.cli import main


def test_export_synthetic_inspect_import(tmp_path, capsys):
    dest = tmp_path / "syn"
    assert main(["export", str(dest), "--synthetic", "3", "--steps", "15", "--fps", "50", "--seed", "4"]) == 0
    assert "wrote LeRobot v3.0 dataset" in capsys.readouterr().out
    assert import_lerobot(dest).equals(synthetic_set(3, 15, fps=50, seed=4))

    assert main(["inspect", str(dest), "--episodes"]) == 0
    out = capsys.readouterr().out
    assert "episodes 3, frames 45" in out and "observation.wrench" in out and "length     15" in out
    assert "stats (mean / std / min / max)" in out

    assert main(["inspect", str(dest), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["total_frames"] == 45

    assert main(["import", str(dest), "--episodes", "0-1"]) == 0
    out = capsys.readouterr().out
    assert (
        "episodes 2, frames 30" in out
        and "ee_quaternion" in out
        and "phases   ['approaching', 'assembling']" in out
    )


def test_reexport_foreign_dataset_with_mapping(native_root, tmp_path, capsys):
    mapfile = tmp_path / "map.yaml"
    mapfile.write_text("observation.pose: ee_pose\naction: action\n")
    dest = tmp_path / "re"
    rc = main(
        [
            "export",
            str(dest),
            "--from",
            str(native_root),
            "--map-file",
            str(mapfile),
            "--map",
            "observation.state=joint_positions",
            "--repo-id",
            "local/re",
        ]
    )
    assert rc == 0
    back = import_lerobot(dest)
    assert (
        back[0].ee_position is not None
        and back[0].initial_pose is not None
        and back[0].joint_positions.shape[1] == 6
    )
    assert main(["import", str(native_root), "--map", "observation.state=joints"]) == 2
    assert "unknown field 'joints'" in capsys.readouterr().err


def test_generator_and_errors(tmp_path, capsys):
    dest = tmp_path / "gen"
    rc = main(
        [
            "export",
            str(dest),
            "--generator",
            "lfd_torch.data.synthetic:synthetic_set",
            "--arg",
            "num_episodes=2",
            "--arg",
            "num_steps=6",
        ]
    )
    assert rc == 0 and import_lerobot(dest).lengths.tolist() == [6, 6]
    assert main(["export", str(dest), "--synthetic", "1"]) == 2
    assert "overwrite=True" in capsys.readouterr().err
    assert main(["inspect", str(tmp_path / "missing")]) == 2
    assert "no such dataset directory" in capsys.readouterr().err


def test_module_entry_point():
    out = subprocess.run([sys.executable, "-m", "lfd_torch.data", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "inspect" in out.stdout and "export" in out.stdout


def _cli(*argv: str) -> subprocess.CompletedProcess[str]:
    """Run the real console entry point (``python -m lfd_torch.data``) in a child process."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parents[2]), *sys.path])}
    return subprocess.run(
        [sys.executable, "-m", "lfd_torch.data", *argv], capture_output=True, text=True, env=env, timeout=300
    )


def test_generator_that_cannot_be_imported_is_a_clear_error(tmp_path):
    out = _cli("export", str(tmp_path / "g"), "--generator", "nonexistent.mod:f")
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    assert (
        "lfd-data export: error: --generator 'nonexistent.mod:f': cannot import module 'nonexistent.mod'"
        in (out.stderr)
    )
    assert not (tmp_path / "g").exists()


@pytest.mark.parametrize(
    "spec, message",
    [
        (
            "lfd_torch.data.synthetic:no_such_function",
            "module 'lfd_torch.data.synthetic' has no 'no_such_function'",
        ),
        ("lfd_torch.data.synthetic:PHASE_NAMES", "'lfd_torch.data.synthetic:PHASE_NAMES' is not callable"),
        ("lfd_torch.data.synthetic", "expects MODULE:FUNCTION"),
    ],
)
def test_generator_errors(tmp_path, capsys, spec, message):
    assert main(["export", str(tmp_path / "g"), "--generator", spec]) == 2
    assert message in capsys.readouterr().err


def test_generator_argument_without_value(tmp_path, capsys):
    argv = [
        "export",
        str(tmp_path / "g"),
        "--generator",
        "lfd_torch.data.synthetic:synthetic_set",
        "--arg",
        "seed",
    ]
    assert main(argv) == 2
    assert "--arg expects KEY=VALUE, got 'seed'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "option, value, message",
    [
        ("--fps", "0", "argument --fps: must be a positive number, got '0'"),
        ("--fps", "-5", "argument --fps: must be a positive number, got '-5'"),
        ("--fps", "nan", "argument --fps: must be a positive number, got 'nan'"),
        ("--steps", "0", "argument --steps: must be a positive integer, got '0'"),
        ("--synthetic", "-1", "argument --synthetic: must be a positive integer, got '-1'"),
    ],
)
def test_synthetic_options_must_be_positive(tmp_path, capsys, option, value, message):
    argv = ["export", str(tmp_path / "s"), "--synthetic", "2", "--steps", "10", option, value]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def test_synthetic_set_refuses_a_bad_fps():
    for fps in (0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="fps must be a positive finite number"):
            synthetic_set(1, 10, fps=fps)


@pytest.mark.parametrize(
    "episodes, message",
    [
        ("5-1", "range '5-1' is reversed"),
        ("a", "'a' is not an episode index"),
        ("1,,2", "'' is not an episode index"),
        ("-1", "'-1' is not an episode index"),
        ("1,0-2", "episode 1 is listed twice"),
    ],
)
def test_bad_episode_lists(tmp_path, capsys, episodes, message):
    dest = tmp_path / "syn"
    assert main(["export", str(dest), "--synthetic", "2", "--steps", "8"]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        main(["import", str(dest), "--episodes", episodes])
    assert exit_info.value.code == 2
    assert f"argument --episodes: {message}" in capsys.readouterr().err
