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
# Headless rendering (lfd_torch.sim.render): Mesa EGL (CPU llvmpipe) and OSMesa. Needs root; skipped
# (with a note) otherwise -- EGL from an already installed libegl-mesa0 is enough on the project machine.
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = "0" ]; then
  if ! ldconfig -p | grep -q libOSMesa || ! ldconfig -p | grep -q libEGL_mesa; then
    (apt-get install -y -q --no-install-recommends libegl1 libegl-mesa0 libosmesa6 >/dev/null 2>&1 \
      || (apt-get update -q >/dev/null 2>&1 && apt-get install -y -q --no-install-recommends libegl1 libegl-mesa0 libosmesa6 >/dev/null 2>&1)) \
      || echo "note: could not apt-get install libegl1 libegl-mesa0 libosmesa6 (offscreen rendering may be unavailable)"
  fi
else
  echo "note: not root / no apt-get: install libegl1 libegl-mesa0 libosmesa6 for headless rendering if missing"
fi
.venv/bin/python -c "import lfd_torch, torch, mujoco; print('lfd_torch setup ok: torch', torch.__version__, 'mujoco', mujoco.__version__)"
