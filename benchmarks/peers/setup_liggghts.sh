#!/usr/bin/env bash
# Install LIGGGHTS 3.8 from Debian (bookworm: `liggghts libliggghts-dev`) for the DEM peer
# benchmark; idempotent (exits at once when both packages are installed).
set -euo pipefail
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
if installed liggghts && installed libliggghts-dev && command -v liggghts >/dev/null 2>&1; then
  echo "LIGGGHTS already installed ($(command -v liggghts), $(dpkg-query -W -f='${Version}' liggghts))"
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
# refresh the package lists only when apt does not know the package
if ! apt-cache policy liggghts 2>/dev/null | grep -q "Candidate: [0-9]"; then
  $SUDO apt-get update -qq
fi
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq liggghts libliggghts-dev
echo "LIGGGHTS installed ($(command -v liggghts), $(dpkg-query -W -f='${Version}' liggghts))"
