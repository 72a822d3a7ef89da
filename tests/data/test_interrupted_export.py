"""Exports killed at each point of the swap leave state that the next export or import handles
(issue 9, item 3): stale ``.<dest>.tmp-*`` folders of the same destination are removed by the next
export; while the destination is absent (between the two renames) an import names the folder holding
the previous dataset, and an export restores it.

The kills are real: a child process runs the export and sends itself SIGKILL at the chosen point, so no
``finally`` / ``except`` of the exporter runs.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from lfd_torch.data import LeRobotFormatError, import_lerobot, synthetic_set

_CHILD = textwrap.dedent(
    """
    import os, signal, sys
    from pathlib import Path
    import torch
    torch.set_num_threads(1)
    from lfd_torch.data import lerobot_export, synthetic_set

    dest, point = Path(sys.argv[1]), sys.argv[2]

    def die():
        os.kill(os.getpid(), signal.SIGKILL)

    if point == "writing":  # in the middle of the export: the second episode is being saved
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        save, calls = LeRobotDataset.save_episode, [0]

        def save_then_die(self, *args, **kwargs):
            calls[0] += 1
            if calls[0] == 2:
                die()
            return save(self, *args, **kwargs)

        LeRobotDataset.save_episode = save_then_die
    else:  # in the swap: after moving the old dataset aside, or after moving the new one in
        rename, swap, calls = os.rename, lerobot_export._swap_into_place, [0]
        stop_after = {"old_moved": 1, "new_moved": 2}[point]

        def rename_then_die(src, dst):
            rename(src, dst)
            calls[0] += 1
            if calls[0] == stop_after:
                die()

        def swap_with_kill(*args, **kwargs):
            os.rename = rename_then_die
            try:
                return swap(*args, **kwargs)
            finally:
                os.rename = rename

        lerobot_export._swap_into_place = swap_with_kill
    synthetic_set(2, 15, fps=100, seed=2).to_lerobot(dest, overwrite=True)
    """
)

FIRST = dict(num_episodes=2, num_steps=15, fps=100, seed=1)
SECOND = dict(num_episodes=2, num_steps=15, fps=100, seed=2)
THIRD = dict(num_episodes=1, num_steps=10, fps=100, seed=3)


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _kill_export_at(dest: Path, point: str) -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parents[2]), *sys.path])}
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(dest), point], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == -signal.SIGKILL, out.stderr[-2000:]


def _leftovers(parent: Path) -> list[Path]:
    return sorted(p for p in parent.iterdir() if p.name.startswith(".out.tmp-"))


def test_killed_while_writing(tmp_path):
    dest = tmp_path / "out"
    synthetic_set(**FIRST).to_lerobot(dest)
    before = _snapshot(dest)
    _kill_export_at(dest, "writing")
    assert _snapshot(dest) == before and len(_leftovers(tmp_path)) == 1
    assert import_lerobot(dest).equals(synthetic_set(**FIRST))

    synthetic_set(**SECOND).to_lerobot(dest, overwrite=True)
    assert [p.name for p in tmp_path.iterdir()] == ["out"], "the stale temp folder is removed"
    assert import_lerobot(dest).equals(synthetic_set(**SECOND))


def test_killed_with_the_destination_moved_aside(tmp_path):
    dest = tmp_path / "out"
    synthetic_set(**FIRST).to_lerobot(dest)
    before = _snapshot(dest)
    _kill_export_at(dest, "old_moved")
    assert not dest.exists()
    (leftover,) = _leftovers(tmp_path)

    with pytest.raises(LeRobotFormatError, match=rf"{dest}: missing.*{leftover.name}/previous"):
        import_lerobot(dest)
    assert not dest.exists(), "import reports, it does not move data"

    with pytest.warns(UserWarning, match=rf"restored {dest} from .*{leftover.name}"):
        with pytest.raises(FileExistsError, match="overwrite=True"):
            synthetic_set(**THIRD).to_lerobot(dest)
    assert _snapshot(dest) == before and [p.name for p in tmp_path.iterdir()] == ["out"]
    assert import_lerobot(dest).equals(synthetic_set(**FIRST))


def test_killed_with_the_destination_moved_aside_then_overwritten(tmp_path):
    dest = tmp_path / "out"
    synthetic_set(**FIRST).to_lerobot(dest)
    _kill_export_at(dest, "old_moved")
    with pytest.warns(UserWarning, match="restored"):
        synthetic_set(**THIRD).to_lerobot(dest, overwrite=True)
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    assert import_lerobot(dest).equals(synthetic_set(**THIRD))


def test_killed_after_the_new_dataset_moved_in(tmp_path):
    dest = tmp_path / "out"
    synthetic_set(**FIRST).to_lerobot(dest)
    _kill_export_at(dest, "new_moved")
    assert len(_leftovers(tmp_path)) == 1
    assert import_lerobot(dest).equals(synthetic_set(**SECOND))

    synthetic_set(**THIRD).to_lerobot(dest, overwrite=True)
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    assert import_lerobot(dest).equals(synthetic_set(**THIRD))


def test_only_stale_folders_of_the_same_destination_are_removed(tmp_path):
    dest = tmp_path / "out"
    synthetic_set(**FIRST).to_lerobot(dest)
    empty = tmp_path / ".out.tmp-k2x9_q0a"  # what a killed export of the previous code left: empty
    empty.mkdir()
    others = [tmp_path / ".outer.tmp-abcdefgh", tmp_path / ".out.tmp-b.tmp-abcdefgh"]  # other destinations
    live = tmp_path / ".out.tmp-live0000"  # an export of `out` still running in another process
    for p in [*others, live]:
        p.mkdir()
    owner = {"pid": os.getppid(), "host": os.uname().nodename, "dest": "out"}
    (live / "lfd_torch_export.json").write_text(json.dumps(owner))
    synthetic_set(**SECOND).to_lerobot(dest, overwrite=True)
    assert not empty.exists()
    assert all(p.exists() for p in others) and live.exists()
