#!/usr/bin/env bash
# The sweep's SLURM engine on a real single-node cluster (Debian's slurmctld, slurmd, munge, started by
# scripts/slurm-local.sh in a folder of this test's own, stopped on every exit path):
#  1. a small sweep as a job array gives the same merged results as the threads engine, bit for bit;
#  2. one array task killed (scancel) mid-run, after the first of its five runs: the runs it finished
#     stay, the resubmission runs only the missing ones, and the sweep ends complete with every run once
#     and the same results as the threads engine.
# Where slurmd or slurmctld cannot run on this machine the test FAILS (it does not skip) and says why.
# usage: slurm_test.sh DIESELMPC SOURCE_DIR FMU_DIR
set -euo pipefail
bin="$1" src="$2" fmus="$3"
work="$(mktemp -d "${TMPDIR:-/tmp}/dmpc_slurm_test.XXXXXX")"
cluster="$work/cluster"
cleanup() {
  bash "$src/scripts/slurm-local.sh" stop "$cluster" || true
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
step() { echo "== $* ($(date +%T))"; }

export PATH="$PATH:/usr/sbin"
# Run inside an outer SLURM job (a CI runner on a cluster), its SLURM_* variables would steer sbatch.
for v in $(compgen -v SLURM_); do unset "$v"; done
# Every temporary folder of dieselmpc and of the tasks (FMU unpack folders) goes here: it must end empty,
# also after a task was cancelled.
export TMPDIR="$work/tmp"
mkdir -p "$TMPDIR"
for exe in munged slurmctld slurmd sbatch squeue scancel sinfo; do
  command -v "$exe" >/dev/null ||
    fail "$exe is not installed: this test needs a real SLURM (scripts/setup.sh installs munge slurmctld slurmd slurm-client)"
done

step "start a single-node cluster in $cluster"
bash "$src/scripts/slurm-local.sh" start "$cluster" 2 ||
  fail "the single-node SLURM cluster did not start on this machine (the daemons' own log lines are above); the SLURM engine cannot be tested here"
export SLURM_CONF="$cluster/slurm.conf"

# Full step/ramp case (30 s warm-up + 70 s): a run takes 0.3-3 s (idle to loaded), so task 0's five runs
# leave time to cancel it after its first.
spec="$work/small.sweep"
cat > "$spec" <<EOF
dieselmpc-sweep 1
system = $src/resources/systems/closed_loop.ssd
tuning = $src/resources/hierarchicalmpc/empc_c.ssv
scenarios = step_ramp
param mpc.eta = list 0.001 0.01
param mpc.soot_max = list 4 6
references = baseline, empc_d
EOF
runs=6
common=(--fmu-dir "$fmus" --quiet)
body() { tail -n +2 "$1"; }  # sweep.csv without its first comment line (it names the folder)

step "threads engine"
"$bin" sweep "$spec" --out "$work/threads" --jobs 2 "${common[@]}" || fail "the threads engine failed"
"$bin" sweep collect "$work/threads" --no-figures > /dev/null || fail "collect of the threads sweep failed"

step "slurm engine: $runs runs as a job array, 2 at a time"
"$bin" sweep "$spec" --out "$work/slurm" --engine slurm --throttle 2 --time 00:10:00 "${common[@]}" ||
  { cat "$work"/slurm/slurm/logs/* >&2 || true; fail "the slurm engine did not complete the sweep"; }
"$bin" sweep collect "$work/slurm" --no-figures > /dev/null || fail "collect of the slurm sweep failed"
cmp <(body "$work/threads/sweep.csv") <(body "$work/slurm/sweep.csv") ||
  { diff <(body "$work/threads/sweep.csv") <(body "$work/slurm/sweep.csv") >&2 || true; fail "slurm results differ from threads results"; }
[ "$(grep -c ',slurm:' "$work/slurm/timings.csv")" -eq "$runs" ] || fail "not every run of the slurm sweep ran in a SLURM task"
echo "threads and slurm: $runs runs, merged results identical"

step "kill one task mid-run, then resubmit"
k="$work/killed"
"$bin" sweep "$spec" --out "$k" --engine slurm --runs-per-task 5 --no-wait "${common[@]}" || fail "submission failed"
job="$(cat "$k/slurm/last_job")"
mapfile -t share0 < <(head -n 5 "$k/slurm/batch-1.ids")
done0() { local n=0 id; for id in "${share0[@]}"; do [ -f "$k/results/$id.result" ] && n=$((n + 1)); done; echo "$n"; }
for _ in $(seq 1 1200); do
  [ "$(done0)" -ge 1 ] && break
  sleep 0.05
done
[ "$(done0)" -ge 1 ] || fail "task 0 of job $job wrote no result within 60 s"
scancel "${job}_0"
for _ in $(seq 1 600); do
  [ -z "$(squeue -h -j "$job" 2>/dev/null)" ] && break
  sleep 0.2
done
[ -z "$(squeue -h -j "$job" 2>/dev/null)" ] || fail "job $job did not end within 120 s"
kept="$(done0)"
echo "task 0 cancelled with $kept of its 5 runs done"
[ "$kept" -lt 5 ] || fail "task 0 finished all its runs before it was cancelled: not killed mid-run (rerun the test)"
before="$(ls "$k/results" | wc -l)"
declare -A stamp
for f in "$k"/results/*.result; do stamp["$f"]="$(stat -c %Y.%N "$f")"; done
"$bin" sweep "$spec" --out "$k" --engine slurm --runs-per-task 5 "${common[@]}" || fail "the resubmission did not complete the sweep"
[ "$(wc -l < "$k/slurm/batch-2.ids")" -eq $((runs - before)) ] ||
  fail "the resubmission ran $(wc -l < "$k/slurm/batch-2.ids") runs, expected the $((runs - before)) missing ones"
for f in "${!stamp[@]}"; do
  [ "${stamp[$f]}" = "$(stat -c %Y.%N "$f")" ] || fail "$f was rewritten by the resubmission (it was done)"
done
"$bin" sweep collect "$k" --no-figures > /dev/null || fail "collect after the resubmission found runs not done"
[ "$(ls -A "$k/results" | wc -l)" -eq "$runs" ] || fail "$(ls -A "$k/results" | wc -l) files in results/, expected $runs"
[ "$(body "$k/sweep.csv" | tail -n +2 | cut -d, -f1 | sort -u | wc -l)" -eq "$runs" ] || fail "a run is missing or duplicated"
cmp <(body "$work/threads/sweep.csv") <(body "$k/sweep.csv") || fail "results after kill + resubmission differ from threads"
echo "killed + resubmitted: $runs runs, each once, identical to threads"
[ -z "$(ls -A "$TMPDIR")" ] || fail "temporary folders left behind: $(ls -A "$TMPDIR" | tr '\n' ' ')"
step "ok"
