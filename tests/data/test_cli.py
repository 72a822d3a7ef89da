"""The ``lfd-data`` console script (run in-process through ``main``)."""

from __future__ import annotations

import json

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
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "lfd_torch.data", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "inspect" in out.stdout and "export" in out.stdout
