#!/usr/bin/env bash
# The shipped closed loop (resources/systems/closed_loop.ssd) on the step/ramp case through the master:
# it runs without failure for the baseline and EMPC-B, and EMPC-B (high NOx penalty) gives lower
# cumulative NOx than the baseline, by the NN and by the physics model (the paper's Table 2 direction).
set -euo pipefail
dieselmpc=$1 fmus=$2 src=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
for f in DieselAirpath EmissionsNN EmissionsPhysics HierarchicalMPC; do ln -s "$fmus/$f.fmu" "$work/$f.fmu"; done
cp "$src"/resources/hierarchicalmpc/*.ssv "$work/"
for t in baseline empc_b; do
  sed "s|source=\"../hierarchicalmpc/baseline.ssv\"|source=\"$t.ssv\"|" "$src/resources/systems/closed_loop.ssd" > "$work/closed_loop_$t.ssd"
done
(cd "$src" && "$dieselmpc" cycle step-ramp --quiet --output "$work/inputs.csv")
integral() {  # tuning variable -> cumulative value printed by --kpi
  "$dieselmpc" simulate "$work/closed_loop_$1.ssd" --input "$work/inputs.csv" --stop 60 \
      --output "$work/$1.csv" --kpi "$2" 2> "$work/$1.err" | sed -n "s/^$2 \[[^]]*\]: integral \([-0-9.e+]*\) .*/\1/p"
}
for var in nn.NOx physics.NOx; do
  base=$(integral baseline "$var"); empc=$(integral empc_b "$var")
  [ -n "$base" ] && [ -n "$empc" ] || { echo "no KPI for $var"; cat "$work"/*.err; exit 1; }
  echo "$var cumulative: baseline $base, EMPC-B $empc"
  awk -v b="$base" -v e="$empc" 'BEGIN { exit !(e < b) }' || { echo "EMPC-B does not lower $var"; exit 1; }
done
rows=$(($(wc -l < "$work/baseline.csv") - 2))
[ "$rows" -eq 1201 ] || { echo "baseline.csv has $rows data rows, expected 1201 (60 s at 0.05 s)"; exit 1; }
