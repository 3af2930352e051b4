#!/usr/bin/env bash
# The main job on the shipped defaults: set up and build, then run the closed loop of the paper
# (DieselAirpath + EmissionsNN + HierarchicalMPC, with EmissionsPhysics as a second opinion) through the
# master on the step/ramp case, the WHTC and the FTP, for the baseline and the EMPC tunings.
# Outputs in out/ (or $1): the exogenous inputs, one results CSV per run, and summary.txt with the KPIs.
#
# Interim: the `dieselmpc paper` subcommand (issue 8: the paper's Tables 2-5, figures, % changes) will
# replace the loop below; this script already runs the same systems and tunings.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$(mkdir -p "${1:-$here/out}" && cd "${1:-$here/out}" && pwd)"
build_dir="${DIESELMPC_BUILD_DIR:-$here/build}"

"$here/scripts/setup.sh" "$build_dir"
dieselmpc="$build_dir/master/cli/dieselmpc"

# A run folder with the system file, the built FMUs and the tunings side by side (sources in the .ssd
# are relative to it). One .ssd per tuning differs only in the controller's parameter binding.
run_dir="$out/system"
rm -rf "$run_dir" && mkdir -p "$run_dir"
for fmu in DieselAirpath EmissionsNN EmissionsPhysics HierarchicalMPC; do
  ln -s "$build_dir/fmus/$fmu.fmu" "$run_dir/$fmu.fmu"
done
cp "$here"/resources/hierarchicalmpc/*.ssv "$run_dir/"
tunings=(baseline empc_a empc_b empc_c empc_d)
for t in "${tunings[@]}"; do
  sed "s/source=\"baseline.ssv\"/source=\"$t.ssv\"/" "$here/resources/systems/closed_loop.ssd" > "$run_dir/closed_loop_$t.ssd"
done

# Exogenous inputs: the step/ramp case (30 s warm-up) and both cycles (100 s warm-up), denormalized
# against the calibrated full-load curve.
(cd "$here" && for s in step-ramp whtc ftp; do "$dieselmpc" cycle "$s" --output "$out/${s//-/_}_inputs.csv"; done)

kpis=nn.NOx,nn.soot,physics.NOx,physics.soot,plant.p_im,mpc.p_im_adj,plant.chi_egr,mpc.chi_egr_adj
run_case() {  # scenario tuning
  local scenario=$1 tuning=$2 log="$out/${1}_${2}.log"
  if "$dieselmpc" simulate "$run_dir/closed_loop_$tuning.ssd" --input "$out/${scenario}_inputs.csv" \
       --stop "$(tail -n 1 "$out/${scenario}_inputs.csv" | cut -d, -f1)" \
       --output "$out/${scenario}_${tuning}.csv" --kpi "$kpis" > "$log" 2>&1; then
    echo "ok     $scenario $tuning"
  else
    echo "FAILED $scenario $tuning (see $log)"
    return 1
  fi
}

# The paper runs all tunings on the step/ramp case and B, C, D on the cycles; A runs on the cycles too.
jobs_list=()
for t in "${tunings[@]}"; do jobs_list+=("step_ramp $t"); done
for c in whtc ftp; do for t in "${tunings[@]}"; do jobs_list+=("$c $t"); done; done

status=0
parallel=$(nproc)
running=0
for j in "${jobs_list[@]}"; do
  # shellcheck disable=SC2086
  run_case $j &
  running=$((running + 1))
  if ((running >= parallel)); then wait -n || status=1; running=$((running - 1)); fi
done
while ((running > 0)); do wait -n || status=1; running=$((running - 1)); done

{
  echo "# dieselmpc closed-loop runs ($(date -u +%Y-%m-%dT%H:%M:%SZ)); KPIs over the whole run incl. warm-up"
  for j in "${jobs_list[@]}"; do
    set -- $j
    echo
    echo "## $1 $2"
    grep -E '^(nn|physics|plant|mpc)\.|steps,' "$out/${1}_${2}.log" || echo "(no results: see ${1}_${2}.log)"
  done
} > "$out/summary.txt"
cat "$out/summary.txt"
echo
echo "results: $out (one CSV per run; summary.txt)"
exit $status
