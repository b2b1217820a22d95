#!/usr/bin/env bash
# Idempotent setup: everything sphdem needs on a fresh Debian 12 machine.
# Creates .venv from the system interpreter (/usr/bin/python3, so that later the Debian-packaged
# YADE module is importable next to numba from PyPI) and installs the package in editable mode.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=.venv
STAMP=$VENV/.sphdem-installed
SYS_PY=/usr/bin/python3

need_apt=()
[ -x "$SYS_PY" ] || need_apt+=(python3)
"$SYS_PY" -c "import ensurepip, venv" 2>/dev/null || need_apt+=(python3-venv)
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${need_apt[*]}"
  if [ "$(id -u)" -ne 0 ]; then echo "setup: need root to apt-get install ${need_apt[*]}" >&2; exit 1; fi
  apt-get update -q
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${need_apt[@]}"
fi

# DEM engines from Debian: LIGGGHTS 3.8 (libliggghts.so.3, driven through ctypes), with OpenMPI
# and mpi4py for LIGGGHTS on several MPI ranks (dem.liggghts_ranks), and YADE 2023.02a (its
# Python module, python3-yade, imported in the sphdem process). As root the setup installs them;
# without root it says what to run, and sphdem runs on the reference engine (the LIGGGHTS and
# YADE tests are then skipped with the same hint).
engine_pkgs=()
for p in liggghts libliggghts-dev openmpi-bin python3-mpi4py yade python3-yade; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || engine_pkgs+=("$p")
done
if [ ${#engine_pkgs[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then
    echo "setup: installing DEM engine packages: ${engine_pkgs[*]}"
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${engine_pkgs[@]}"
  else
    echo "setup: DEM engine packages not installed and not root: run 'sudo apt-get install ${engine_pkgs[*]}' to use dem.engine: liggghts / yade" >&2
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV from $SYS_PY"
  "$SYS_PY" -m venv --system-site-packages "$VENV"
fi

# Re-install only when the package metadata changed since the last successful install.
if [ ! -f "$STAMP" ] || [ pyproject.toml -nt "$STAMP" ]; then
  echo "setup: installing Python dependencies into $VENV"
  "$VENV/bin/python" -m pip install -q --upgrade pip
  # --ignore-installed: every dependency goes into the venv, so the Debian python3-* modules that
  # liggghts/yade pull into the system site (numpy 1.24, scipy 1.10, matplotlib 3.6, contourpy,
  # built for numpy 1.x) are shadowed and never mixed with the venv's numpy; the system site
  # stays visible for YADE itself
  "$VENV/bin/python" -m pip install -q --ignore-installed -e '.[test]'
  touch "$STAMP"
fi
"$VENV/bin/python" -c "import numba, h5py, yaml, numpy, scipy, matplotlib.pyplot" \
  || { rm -f "$STAMP"; echo "setup: dependency import failed; re-run make" >&2; exit 1; }
