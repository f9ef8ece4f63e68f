#!/usr/bin/env bash
# Installs the Debian (bookworm) packages cannula builds with. Idempotent; uses sudo when not root.
#   --browser  also what the viewer's browser tests need (Chromium, its driver, Selenium)
set -euo pipefail
packages=(cmake ninja-build g++ libeigen3-dev libyaml-cpp-dev nlohmann-json3-dev libcli11-dev
          libgtest-dev libbenchmark-dev libfcl-dev libccd-dev libassimp-dev liboctomap-dev
          libompl-dev libboost-serialization-dev libboost-filesystem-dev libboost-system-dev
          libpagmo-dev libssl-dev
          python3 python3-dev pybind11-dev python3-numpy python3-pytest python3-distributed
          python3-matplotlib libjs-three)
if [[ "${1:-}" == "--browser" ]]; then
  packages+=(chromium chromium-driver python3-selenium)
fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
as_root=()
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  as_root=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -qq
"${as_root[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
