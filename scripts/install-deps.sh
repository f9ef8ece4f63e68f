#!/usr/bin/env bash
# Installs the Debian (bookworm) packages cannula builds with. Idempotent; uses sudo when not root.
#   --browser  also what the viewer's browser tests need (Chromium, its driver, Selenium),
#              with their recommended packages (fonts, the GPU-less rendering pieces), as the
#              tests were run with
set -euo pipefail
packages=(cmake ninja-build g++ libeigen3-dev libyaml-cpp-dev nlohmann-json3-dev libcli11-dev
          libgtest-dev libbenchmark-dev libfcl-dev libccd-dev libassimp-dev liboctomap-dev
          libompl-dev libboost-serialization-dev libboost-filesystem-dev libboost-system-dev
          libpagmo-dev libssl-dev
          python3 python3-dev pybind11-dev python3-numpy python3-pytest python3-distributed
          python3-matplotlib libjs-three)
browser=()
if [[ "${1:-}" == "--browser" ]]; then
  browser=(chromium chromium-driver python3-selenium)
fi
missing_of() {
  local p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}
mapfile -t missing < <(missing_of "${packages[@]}")
mapfile -t missing_browser < <(missing_of "${browser[@]}")
if [ ${#missing[@]} -eq 0 ] && [ ${#missing_browser[@]} -eq 0 ]; then
  exit 0
fi
as_root=()
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || {
    echo "install-deps: need root or sudo to install: ${missing[*]} ${missing_browser[*]}" >&2
    exit 1
  }
  as_root=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -qq
if [ ${#missing[@]} -gt 0 ]; then
  "${as_root[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
if [ ${#missing_browser[@]} -gt 0 ]; then
  "${as_root[@]}" apt-get install -y -qq "${missing_browser[@]}"
fi
