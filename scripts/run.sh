#!/usr/bin/env bash
# The main job: set up and build, then run the paper's study (`dieselmpc paper`: the step/ramp case, the
# WHTC and the FTP for the baseline and EMPC-A..D, in parallel) on the shipped defaults into out/ (or into
# the folder given first).
# Writes out/report.md (Tables 2-5 beside the paper's, figures, per-run KPIs, run summary), the tables as
# CSV, the figures as PNG and every run's time series; prints the tables. Extra arguments go to
# `dieselmpc paper` (e.g. --tunings baseline,empc_b --duration 120); see `dieselmpc paper --help`.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$here/out"
if (($# > 0)) && [[ $1 != -* ]]; then out=$1; shift; fi
build_dir="${DIESELMPC_BUILD_DIR:-$here/build}"

"$here/scripts/setup.sh" "$build_dir"
mkdir -p "$out"
# FMUs from the build's fmus/ folder, system, tunings and calibration from resources/ (the defaults).
exec "$build_dir/master/cli/dieselmpc" paper --out "$out" --fmu-dir "$build_dir/fmus" "$@"
