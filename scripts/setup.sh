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
# Headless rendering (lfd_torch.sim.render): Mesa EGL (CPU llvmpipe) and OSMesa; the tests render under
# both (tests/experiments/test_headless_gl.py) and FAIL when one is missing. Installed with apt-get as
# root, or through passwordless sudo (CI runners); otherwise a warning says what to install.
GL_PKGS="libegl1 libegl-mesa0 libosmesa6"
have_gl_libs() {
  local cache
  cache=$( (ldconfig -p || /sbin/ldconfig -p) 2>/dev/null ) || return 1
  grep -q "libOSMesa\.so" <<<"$cache" && grep -q "libEGL_mesa\.so" <<<"$cache"
}
if ! have_gl_libs; then
  SUDO=""
  if [ "$(id -u)" != "0" ] && command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    SUDO="sudo -n"
  fi
  if command -v apt-get >/dev/null 2>&1 && { [ "$(id -u)" = "0" ] || [ -n "$SUDO" ]; }; then
    # shellcheck disable=SC2086
    $SUDO apt-get install -y -q --no-install-recommends $GL_PKGS >/dev/null 2>&1 \
      || { $SUDO apt-get update -q >/dev/null 2>&1 \
           && $SUDO apt-get install -y -q --no-install-recommends $GL_PKGS >/dev/null 2>&1; } \
      || echo "warning: apt-get install $GL_PKGS failed"
  fi
  if ! have_gl_libs; then
    echo "WARNING: libOSMesa / libEGL_mesa not found: install $GL_PKGS (as root) for headless rendering;" \
      "tests/experiments/test_headless_gl.py fails without them"
  fi
fi
.venv/bin/python -c "import lfd_torch, torch, mujoco; print('lfd_torch setup ok: torch', torch.__version__, 'mujoco', mujoco.__version__)"
