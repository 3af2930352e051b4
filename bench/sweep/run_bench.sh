#!/usr/bin/env bash
# Whole-command timings of `dieselmpc sweep` (docs/sweep.md, "Measured"): runs per hour with the threads
# engine (the shipped spec: 45 step/ramp runs; 4 WHTC runs), and the overhead per SLURM task against the
# same 6 runs in process (6 tasks of 1 run, 2 tasks of 3 runs) on a local single-node cluster
# (scripts/slurm-local.sh), plus a task's own start alone. Prints wall and CPU time and the load before and
# after each; a shared host skews wall times (CPU time is the figure to compare then).
# Usage: bench/sweep/run_bench.sh [build-dir]     (default: build; needs munge + SLURM for the second part)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
src="$(cd "$here/../.." && pwd)"
build="$(cd "${1:-$src/build}" && pwd)"
bin="$build/master/cli/dieselmpc"
tmp="$(mktemp -d)"
cluster="$tmp/cluster"
trap 'bash "$src/scripts/slurm-local.sh" stop "$cluster" || true; rm -rf "$tmp"' EXIT
for v in $(compgen -v SLURM_); do unset "$v"; done
load() { cut -d' ' -f1-3 /proc/loadavg; }
timed() {  # label, command...
  local label="$1" before
  shift
  before="$(load)"
  /usr/bin/time -f "%e %U %S" -o "$tmp/time" "$@" > /dev/null 2>&1 || { echo "$label: FAILED" >&2; return 1; }
  read -r wall user sys < "$tmp/time"
  printf '| %s | %s s | %.2f s | %s -> %s |\n' "$label" "$wall" "$(awk -v u="$user" -v s="$sys" 'BEGIN {print u + s}')" "$before" "$(load)"
}
runs_cpu() { grep -h '^cpu_s' "$1"/results/*.result | awk '{s += $2; n++} END {printf "%.2f s CPU in %d runs (%.3f s per run)", s, n, s / n}'; }
cat > "$tmp/whtc4.sweep" <<EOF
dieselmpc-sweep 1
system = $src/resources/systems/closed_loop.ssd
tuning = $src/resources/hierarchicalmpc/empc_c.ssv
scenarios = whtc
param mpc.eta = list 0.001 0.01
references = baseline, empc_b
EOF
cat > "$tmp/six.sweep" <<EOF
dieselmpc-sweep 1
system = $src/resources/systems/closed_loop.ssd
tuning = $src/resources/hierarchicalmpc/empc_c.ssv
scenarios = step_ramp
param mpc.eta = list 0.001 0.01
param mpc.soot_max = list 4 6
references = baseline, empc_d
EOF
common=(--fmu-dir "$build/fmus" --quiet)
echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2), $(nproc) cores"
echo
echo "| what | wall | CPU (user + sys) | load before -> after |"
echo "| --- | ---: | ---: | --- |"
timed "threads: shipped spec, 45 step/ramp runs" "$bin" sweep "$src/resources/sweeps/empc_weights.sweep" --out "$tmp/ew" "${common[@]}"
timed "threads: 4 WHTC runs" "$bin" sweep "$tmp/whtc4.sweep" --out "$tmp/w4" "${common[@]}"
timed "threads: 6 step/ramp runs" "$bin" sweep "$tmp/six.sweep" --out "$tmp/t6" --jobs 2 "${common[@]}"
ls "$tmp/t6/results" | sed 's/\.result$//' > "$tmp/t6/ids"
timed "a SLURM task's own start, nothing to run" "$bin" sweep task "$tmp/t6" --batch "$tmp/t6/ids" --index 0
if bash "$src/scripts/slurm-local.sh" start "$cluster" 2 > /dev/null; then
  export SLURM_CONF="$cluster/slurm.conf"
  timed "slurm: the 6 runs as 6 tasks, --throttle 2" "$bin" sweep "$tmp/six.sweep" --out "$tmp/s6" --engine slurm --throttle 2 "${common[@]}"
  timed "slurm: the 6 runs as 2 tasks of 3" "$bin" sweep "$tmp/six.sweep" --out "$tmp/s3" --engine slurm --runs-per-task 3 "${common[@]}"
else
  echo "(no local SLURM cluster: the SLURM rows are left out)"
fi
echo
echo "per-run CPU (the runs' threads, from the result files):"
for d in ew w4 t6 s6 s3; do [ -d "$tmp/$d/results" ] && echo "- $d: $(runs_cpu "$tmp/$d")"; done
echo "(wall: the slurm rows against 'threads: 6 step/ramp runs' give the overhead per task, 2 tasks at a time)"
