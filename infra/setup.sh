#!/usr/bin/env bash
# Set up the project's virtual environment from project files only.
#   bash infra/setup.sh [VENV]      (default .venv)
# 1. CPU torch wheel first (torch==2.13.0 comes from local disk; an unpinned torch would
#    pull a multi-GB CUDA build). 2. The package with its test extra, editable, within the
#    versions of infra/constraints.txt.
# 3. System tools the tests use (ROS urdfdom's check_urdf, headless chromium), best effort.
set -euo pipefail
VENV="${1:-.venv}"
[[ -x "$VENV/bin/python" ]] || python3 -m venv "$VENV"
PIP="$VENV/bin/python -m pip"
$PIP install -q --upgrade pip
$PIP install -q "torch==2.13.0"
# within the versions the suite and benchmarks were measured with (infra/constraints.txt)
$PIP install -q -c "$(dirname "$0")/constraints.txt" -e ".[test]"
# Debian packages: check_urdf (URDF checks) and headless chromium (the HTML report's browser test)
MISSING=()
command -v check_urdf >/dev/null 2>&1 || MISSING+=(liburdfdom-tools)
command -v chromium >/dev/null 2>&1 || MISSING+=(chromium)
if [[ ${#MISSING[@]} -gt 0 ]]; then
  if command -v apt-get >/dev/null 2>&1 && [[ $(id -u) == 0 ]]; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${MISSING[@]}") >/dev/null 2>&1 \
      || echo "note: could not install ${MISSING[*]}; the tests that need them will skip" >&2
  else
    echo "note: ${MISSING[*]} missing; install with: sudo apt-get install ${MISSING[*]}" >&2
  fi
fi
"$VENV/bin/python" -c "import torch, mujoco, trimesh; print('t2r set-up ok: torch', torch.__version__, 'mujoco', mujoco.__version__)"
