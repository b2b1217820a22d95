#!/usr/bin/env bash
# Install YADE 2023.02a from Debian (bookworm: `yade python3-yade`) for the DEM peer benchmark;
# idempotent (exits at once when both packages are installed).  --no-install-recommends keeps
# out systemd, ModemManager, avahi and the other desktop recommends (about 60 packages instead
# of 105); yade runs headless (`yade -n -x script.py`) without them.
set -euo pipefail
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
if installed yade && installed python3-yade && command -v yade >/dev/null 2>&1; then
  echo "YADE already installed ($(command -v yade), $(dpkg-query -W -f='${Version}' yade))"
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
# refresh the package lists only when apt has none, or when the candidate is unknown
if ! apt-cache policy yade 2>/dev/null | grep -q "Candidate: [0-9]"; then
  $SUDO apt-get update -qq
fi
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends yade python3-yade
echo "YADE installed ($(command -v yade), $(dpkg-query -W -f='${Version}' yade))"
