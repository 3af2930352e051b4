#!/usr/bin/env bash
# The built SSP archive (<build>/closed_loop.ssp, master/system/CMakeLists.txt): a zip with
# SystemStructure.ssd at the root and everything it refers to inside, schema-valid against the official
# SSP 1.0 schema (when given), every component with connectors; and `dieselmpc simulate` runs it directly,
# giving the same time series as the .ssd it was packed from (both on the baseline tuning).
set -euo pipefail
dieselmpc=$1 fmus=$2 src=$3 ssp=$4 work=$5 schema=${6:-}
rm -rf "$work" && mkdir -p "$work/x"
(cd "$work/x" && unzip -q "$ssp")
[ -f "$work/x/SystemStructure.ssd" ] || { echo "no SystemStructure.ssd at the archive's root"; exit 1; }
# Every source and binding is inside the archive.
grep -o 'source="[^"]*"' "$work/x/SystemStructure.ssd" | sed 's/source="\(.*\)"/\1/' | while read -r f; do
  case "$f" in /*|*..*) echo "source $f points outside the archive"; exit 1 ;; esac
  [ -f "$work/x/$f" ] || { echo "source $f is not in the archive"; exit 1; }
done
for c in plant nn physics mpc; do
  awk -v c="$c" '$0 ~ "<ssd:Component name=\""c"\"" {f=1} f && /<ssd:Connector / {n++} f && /<\/ssd:Component>/ {exit} END {exit !(n > 0)}' \
    "$work/x/SystemStructure.ssd" || { echo "component $c declares no connectors"; exit 1; }
done
if [ -n "$schema" ] && [ -d "$schema" ]; then
  xmllint --noout --schema "$schema/SystemStructureDescription.xsd" "$work/x/SystemStructure.ssd"
  for v in "$work"/x/resources/*.ssv; do xmllint --noout --schema "$schema/SystemStructureParameterValues.xsd" "$v"; done
else
  echo "note: no SSP schema given: the archive is not schema-validated"
fi
(cd "$src" && "$dieselmpc" cycle step-ramp --quiet --output "$work/inputs.csv")
"$dieselmpc" simulate "$ssp" --input "$work/inputs.csv" --stop 20 --quiet --output "$work/ssp.csv"
"$dieselmpc" simulate "$src/resources/systems/closed_loop.ssd" --fmu-dir "$fmus" --input "$work/inputs.csv" --stop 20 \
    --quiet --output "$work/ssd.csv"
cmp "$work/ssp.csv" "$work/ssd.csv" || { echo "the .ssp run differs from the .ssd run"; exit 1; }
echo "closed_loop.ssp: valid, self-contained, and its run equals the .ssd's ($(($(wc -l < "$work/ssp.csv") - 2)) rows)"
