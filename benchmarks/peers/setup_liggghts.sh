#!/usr/bin/env bash
# Install LIGGGHTS 3.8 from Debian (bookworm) for the DEM peer benchmark; idempotent.
set -euo pipefail
if command -v liggghts >/dev/null 2>&1; then
  echo "LIGGGHTS already installed ($(command -v liggghts))"
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq liggghts libliggghts-dev
