#!/usr/bin/env bash
# Create ./.venv and install lfd_torch with everything it needs, offline-capable on the project machine.
# Idempotent: re-running only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip 2>&1 | grep -v "is ignored" || true
# torch + torchvision come from the machine's local wheels (see README); nvjitlink pinned alongside.
.venv/bin/python -m pip install -q -e ".[data,dev]" 2>&1 | grep -v "is ignored" || true
# lerobot 0.4.4 declares torch<2.11 and pulls a ~4 GB tree; its dataset code needs only the `data` extra.
.venv/bin/python -m pip install -q --no-deps "lerobot==0.4.4" 2>&1 | grep -v "is ignored" || true
.venv/bin/python -c "import lfd_torch, torch, mujoco; print('lfd_torch setup ok: torch', torch.__version__, 'mujoco', mujoco.__version__)"
