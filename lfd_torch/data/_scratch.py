"""The exporter's scratch folders and the recovery from an export killed at any point.

While ``to_lerobot(dest)`` runs, ``<parent>/.<name>.tmp-XXXXXXXX/`` (``tempfile.mkdtemp``) holds
``lfd_torch_export.json`` (the owner's pid, host and the destination name), ``dataset/`` (the new
dataset being written) and, between the two renames of the swap, ``previous/`` (the old ``dest``). An
export killed (SIGKILL, power loss) leaves that folder behind; what it means depends on where it stopped:

=================================  ===================  =============================================
killed                             ``dest``             the leftover
=================================  ===================  =============================================
while writing                      untouched            an incomplete new dataset: stale
after ``dest -> previous``         **absent**           ``previous/`` is the only copy of the old
                                                        dataset (``dataset/`` the complete new one)
after ``dataset -> dest``          the new dataset      ``previous/`` is the replaced one: stale
=================================  ===================  =============================================

The next export to the same ``dest`` restores ``previous/`` when ``dest`` is absent (with a warning)
and removes the stale folders; an import of an absent ``dest`` names the folder holding its previous
dataset. Folders whose owner is still running, or runs on another host (its liveness cannot be checked
from here), are left alone.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "Leftover",
    "create_scratch",
    "find_leftovers",
    "missing_destination_hint",
    "recover",
    "remove_scratch",
]

OWNER_FILE = "lfd_torch_export.json"
_MKDTEMP_SUFFIX = re.compile(
    r"[a-z0-9_]{8}"
)  # tempfile's random part: tells `.a.tmp-*` from `.a.tmp-b.tmp-*`
_ACTIVE: set[str] = set()  # scratch folders of exports running in this process


@dataclass(frozen=True)
class Leftover:
    """A scratch folder of an export to the destination in question.

    :param path: the folder.
    :param live: its owner may still be running (this process, a live pid on this host, or another host).
    """

    path: Path
    live: bool

    @property
    def previous(self) -> Path:
        """Where the swap moves the old destination before moving the new dataset in."""
        return self.path / "previous"

    @property
    def dataset(self) -> Path:
        """Where the new dataset is written."""
        return self.path / "dataset"


def _prefix(dest: Path) -> str:
    return f".{dest.name}.tmp-"


def _read_owner(folder: Path) -> dict[str, Any] | None:
    try:
        owner = json.loads((folder / OWNER_FILE).read_text())
    except (OSError, ValueError):
        return None
    return owner if isinstance(owner, dict) else None


def _alive(folder: Path, owner: dict[str, Any] | None) -> bool:
    if str(folder) in _ACTIVE:
        return True
    if owner is None:  # killed before it was written, or left by an older lfd_torch
        return False
    if owner.get("host") != socket.gethostname():
        return True
    pid = owner.get("pid")
    if not isinstance(pid, int) or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a process of another user has that pid
        return True
    return True


def find_leftovers(dest: Path) -> list[Leftover]:
    """Scratch folders of exports to ``dest`` (not to other destinations sharing its parent)."""
    parent, prefix = dest.parent, _prefix(dest)
    if not parent.is_dir():
        return []
    out = []
    for p in sorted(parent.iterdir()):
        if not p.name.startswith(prefix) or not p.is_dir():
            continue
        owner = _read_owner(p)
        if owner is not None and owner.get("dest") != dest.name:
            continue
        if owner is None and not _MKDTEMP_SUFFIX.fullmatch(p.name[len(prefix) :]):
            continue
        out.append(Leftover(p, _alive(p, owner)))
    return out


def create_scratch(dest: Path) -> Path:
    """A new scratch folder next to ``dest``, recording its owner."""
    scratch = Path(tempfile.mkdtemp(prefix=_prefix(dest), dir=dest.parent))
    _ACTIVE.add(str(scratch))
    owner = {"pid": os.getpid(), "host": socket.gethostname(), "dest": dest.name}
    (scratch / OWNER_FILE).write_text(json.dumps(owner))
    return scratch


def remove_scratch(scratch: Path) -> None:
    """Remove a scratch folder of this process."""
    shutil.rmtree(scratch, ignore_errors=True)
    _ACTIVE.discard(str(scratch))


def recover(dest: Path, owner: str = "to_lerobot") -> None:
    """Before an export to ``dest``: restore ``dest`` from an interrupted swap, remove stale folders.

    :raises FileExistsError: when ``dest`` is absent and several leftovers hold a previous dataset (which
        one is ``dest`` cannot be told; they are named, and left as they are).
    """
    stale = [x for x in find_leftovers(dest) if not x.live]
    if not dest.exists():
        restorable = [x for x in stale if x.previous.is_dir()]
        if len(restorable) > 1:
            names = ", ".join(str(x.previous) for x in restorable)
            raise FileExistsError(
                f"{owner}: {dest} is missing and several interrupted exports left a previous dataset "
                f"({names}); move the right one to {dest} and remove the others"
            )
        if restorable:
            os.rename(restorable[0].previous, dest)
            warnings.warn(
                f"{owner}: restored {dest} from {restorable[0].path} (an export to it was killed "
                "between moving the old dataset aside and moving the new one in)",
                UserWarning,
                stacklevel=3,
            )
    for x in stale:
        shutil.rmtree(x.path, ignore_errors=True)


def missing_destination_hint(dest: Path) -> str | None:
    """For a reader of an absent ``dest``: a sentence naming the leftover that holds its previous dataset."""
    held = [x for x in find_leftovers(dest) if x.previous.is_dir()]
    if not held:
        return None
    x = held[-1]
    state = "an export to it is swapping datasets now" if x.live else "an export to it was interrupted"
    new = f" (the new one, complete, in {x.dataset})" if x.dataset.is_dir() else ""
    others = f"; other leftovers: {[str(y.path) for y in held[:-1]]}" if len(held) > 1 else ""
    return (
        f"{state} between its two renames and the previous dataset is in {x.previous}{new}{others}. "
        f"The next export to {dest} restores it first, or move it back yourself: mv '{x.previous}' '{dest}'"
    )
