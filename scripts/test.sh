#!/usr/bin/env bash
# The project's test command: set up (installing missing packages), build, run every test.
# Usage: scripts/test.sh [extra ctest arguments]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir="${DIESELMPC_BUILD_DIR:-$here/build}"
"$here/scripts/setup.sh" "$build_dir"
cd "$build_dir"
ctest --output-on-failure --parallel "$(nproc)" --timeout 1500 "$@"
