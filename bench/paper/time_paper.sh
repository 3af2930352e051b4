#!/usr/bin/env bash
# time_paper.sh DIESELMPC SPLIT FMU_DIR OUT [paper options]: the whole study, timed, then the time split.
set -euo pipefail
dieselmpc=$1 split=$2 fmus=$3 out=$4
shift 4
rm -rf "$out"
start=$(date +%s.%N)
"$dieselmpc" paper --quiet --out "$out" --fmu-dir "$fmus" "$@" > /dev/null || echo "(some runs failed: see $out/report.md)"
end=$(date +%s.%N)
echo "whole study (wall, incl. loading, tables and figures): $(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }') s on $(nproc) cores"
"$split" "$out"
