#!/usr/bin/env bash
# Install the Debian packages dieselmpc needs (only those missing), then configure and build.
# Usage: scripts/setup.sh [build-dir]   (default: build)
#        scripts/setup.sh --packages-only [extra Debian packages]   (no build; scripts/sanitize.sh, fuzz.sh)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
packages_only=0
extra_packages=()
if [[ "${1:-}" == "--packages-only" ]]; then packages_only=1; shift; extra_packages=("$@"); set --; fi
build_dir="${1:-$here/build}"

packages=(
  g++ cmake ninja-build pkg-config make
  libeigen3-dev libsundials-dev libnlopt-dev libnlopt-cxx-dev
  libxml2-dev libxml2-utils libzip-dev zip unzip
  libcairo2-dev fonts-dejavu-core
  libgtest-dev libgmock-dev libbenchmark-dev
  binutils
  munge slurmctld slurmd slurm-client
)
packages+=("${extra_packages[@]}")
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing missing Debian packages: ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  "${sudo_cmd[@]}" apt-get update -qq
  # munge's and SLURM's packages start their system services when installed; the sweep's cluster is our
  # own throw-away one (scripts/slurm-local.sh), and slurmd's service fails without a site slurm.conf,
  # which would fail the install. So no service is started during it (policy-rc.d, as Docker images have).
  policy=/usr/sbin/policy-rc.d
  if [ ! -e "$policy" ]; then
    printf '#!/bin/sh\nexit 101\n' | "${sudo_cmd[@]}" tee "$policy" >/dev/null
    "${sudo_cmd[@]}" chmod 755 "$policy"
    trap '"${sudo_cmd[@]}" rm -f "$policy"' EXIT
  fi
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
  if [ -n "$(trap -p EXIT)" ]; then
    "${sudo_cmd[@]}" rm -f "$policy"
    trap - EXIT
  fi
fi
((packages_only)) && exit 0

# DIESELMPC_WERROR=ON|OFF (scripts/test.sh sets ON when CI=true): warnings as errors; unset keeps the cache's value.
cmake -S "$here" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  ${DIESELMPC_WERROR:+"-DDIESELMPC_WERROR=$DIESELMPC_WERROR"}
cmake --build "$build_dir" --parallel "$(nproc)"
