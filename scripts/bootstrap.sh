#!/usr/bin/env bash
# Create .venv and install what nnsmc needs on a fresh Debian 12 machine.
# Installs only what is missing, so a second run is quick.  Sourced by run.sh and test.sh.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${NNSMC_VENV:-$ROOT/.venv}"

# System libraries: OSMesa for headless rendering (MUJOCO_GL=osmesa).
need_apt=()
if ! ldconfig -p 2>/dev/null | grep -q 'libOSMesa.so'; then need_apt+=(libosmesa6); fi
if ! ldconfig -p 2>/dev/null | grep -q 'libGL.so.1'; then need_apt+=(libgl1); fi
if ((${#need_apt[@]})); then
  if command -v apt-get >/dev/null 2>&1; then
    SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
    echo "bootstrap: installing system packages: ${need_apt[*]}" >&2
    # A fresh machine has no package lists.
    $SUDO apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >&2
  else
    echo "bootstrap: warning: cannot install ${need_apt[*]} (no apt-get); rendering may be unavailable" >&2
  fi
fi

if [[ ! -x "$VENV/bin/python" ]]; then
  echo "bootstrap: creating $VENV" >&2
  python3 -m venv "$VENV"
fi
# Reinstall only when pyproject.toml changed since the last install.
stamp="$VENV/.nnsmc-installed"
if [[ ! -f "$stamp" ]] || [[ "$ROOT/pyproject.toml" -nt "$stamp" ]]; then
  echo "bootstrap: installing nnsmc and its dependencies into $VENV" >&2
  "$VENV/bin/python" -m pip install -q --upgrade pip >&2
  "$VENV/bin/python" -m pip install -q -e "$ROOT[dev]" >&2
  touch "$stamp"
fi
export PATH="$VENV/bin:$PATH"
