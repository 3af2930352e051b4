#!/usr/bin/env bash
# time_whtc_loop.sh DIESELMPC SPLIT FMU_DIR OUT [TUNING]: the reference measurement of issue 16 — one WHTC
# closed loop (plant, NN, physics, MPC, recording) pinned to one core, with the load average before and
# after, the process's user + system CPU time, and the run summary's per-component split (wall and thread CPU).
set -euo pipefail
dieselmpc=$1 split=$2 fmus=$3 out=$4 tuning=${5:-baseline}
rm -rf "$out"
echo "load before: $(uptime)"
/usr/bin/time -f "process: %U s user + %S s system CPU, %e s wall" taskset -c 0 \
  "$dieselmpc" paper --quiet --no-figures --jobs 1 --scenarios whtc --tunings "$tuning" --out "$out" --fmu-dir "$fmus" > /dev/null
echo "load after: $(uptime)"
"$split" "$out"
