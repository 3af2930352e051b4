#!/usr/bin/env bash
# Whole-command timing of `dieselmpc simulate` over 10^6 communication steps with the trivial Gain
# fixture FMU (1 and 4 in a chain), with and without a CSV row per step.
# Usage: time_simulate.sh <dieselmpc> <fixture dir with Gain.fmu>
set -euo pipefail
cli="$1"
fixtures="$2"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cp "$fixtures/Gain.fmu" "$work/"
chain() {  # chain <n>: v -> g1 -> ... -> gn
  local n="$1"
  {
    echo '<?xml version="1.0"?>'
    echo '<ssd:SystemStructureDescription version="1.0" name="chain" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"><ssd:System name="r">'
    echo '<ssd:Connectors><ssd:Connector name="v" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors><ssd:Elements>'
    for ((i = 1; i <= n; i++)); do echo "<ssd:Component name=\"g$i\" source=\"Gain.fmu\"/>"; done
    echo '</ssd:Elements><ssd:Connections><ssd:Connection startConnector="v" endElement="g1" endConnector="u"/>'
    for ((i = 1; i < n; i++)); do echo "<ssd:Connection startElement=\"g$i\" startConnector=\"y\" endElement=\"g$((i + 1))\" endConnector=\"u\"/>"; done
    echo '</ssd:Connections></ssd:System></ssd:SystemStructureDescription>'
  } > "$work/chain$n.ssd"
}
printf 'time,v\n0,1\n1000,2\n' > "$work/in.csv"
for n in 1 4; do
  chain "$n"
  for every in 1 1000000; do
    start=$(date +%s.%N)
    "$cli" simulate "$work/chain$n.ssd" --input "$work/in.csv" --stop 1000 --step 0.001 --every "$every" -q -o "$work/out.csv"
    end=$(date +%s.%N)
    rows=$(($(wc -l < "$work/out.csv") - 2))
    awk -v n="$n" -v e="$every" -v s="$start" -v t="$end" -v r="$rows" 'BEGIN {
      w = t - s; printf "simulate: %d FMU(s), 1e6 steps, %7d CSV rows: %.3f s wall, %.0f ns/step, %.0f ns/(FMU step)\n", n, r, w, w * 1e3, w * 1e3 / n }'
  done
done
