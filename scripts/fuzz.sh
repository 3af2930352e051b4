#!/usr/bin/env bash
# libFuzzer (Debian's clang) on every reader of files that come from elsewhere: model descriptions
# and the FMI rule checker, SSP, CSV, ELF, NN weights, LPV tables, calibration tables.
# Usage:
#   scripts/fuzz.sh [SECONDS]          each target for SECONDS (default 60), in build-fuzz/
#   scripts/fuzz.sh --smoke            each target 10 s (what CI runs)
#   FUZZ_TARGETS="fuzz_elf fuzz_csv"   only these
# Seed corpora: the shipped files (FMU model descriptions and binaries, systems, datasets, weights,
# LPV and calibration tables) plus long generated inputs (tens of kB: length-dependent faults).
# A crash leaves crash-* in build-fuzz/findings/<target>/ and fails the script; turn it into a test.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir="${DIESELMPC_FUZZ_BUILD_DIR:-$here/build-fuzz}"
seconds="${1:-60}"
[[ "$seconds" == "--smoke" ]] && seconds=10
targets=(${FUZZ_TARGETS:-fuzz_model_description fuzz_ssp fuzz_csv fuzz_elf fuzz_weights fuzz_lpv fuzz_calibration})

"$here/scripts/setup.sh" --packages-only clang libclang-rt-14-dev
CC=clang CXX=clang++ cmake -S "$here" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DDIESELMPC_SANITIZE=address,undefined -DDIESELMPC_FUZZ=ON -DDIESELMPC_BUILD_TESTS=OFF -DDIESELMPC_BUILD_BENCH=OFF \
  -DCMAKE_C_COMPILER_LAUNCHER="${CMAKE_C_COMPILER_LAUNCHER:-}" -DCMAKE_CXX_COMPILER_LAUNCHER="${CMAKE_CXX_COMPILER_LAUNCHER:-}" >/dev/null
cmake --build "$build_dir" --parallel "$(nproc)" --target "${targets[@]}"

# Seeds. Shipped FMUs are those of the normal build when it exists (build/fmus), else none.
seeds="$build_dir/seeds"
rm -rf "$seeds"
mkdir -p "$seeds"/{fuzz_model_description,fuzz_ssp,fuzz_csv,fuzz_elf,fuzz_weights,fuzz_lpv,fuzz_calibration}
n=0
add() { cp "$2" "$seeds/$1/seed$((n++))" 2>/dev/null || true; }
for f in "$here"/tests/fixtures/*/modelDescription.xml "$here"/build/fmus/*/modelDescription.xml; do [[ -f $f ]] && add fuzz_model_description "$f"; done
for f in "$here"/tests/fixtures/systems/*.ssd "$here"/tests/fixtures/systems/*.ssv "$here"/resources/systems/*.ss[dv]; do [[ -f $f ]] && add fuzz_ssp "$f"; done
for f in "$here"/tests/fixtures/systems/*.csv "$here"/resources/calibration/*.csv "$here"/cycles/*.csv; do [[ -f $f ]] && add fuzz_csv "$f"; done
for f in "$here"/build/fmus/*/binaries/linux64/*.so "$here"/build/tests/fixtures/*/lib/*.so; do [[ -f $f ]] && add fuzz_elf "$f"; done
for f in "$here"/resources/emissionsnn/*.weights; do [[ -f $f ]] && add fuzz_weights "$f"; done
for f in "$here"/resources/lpv/*.txt; do [[ -f $f ]] && add fuzz_lpv "$f"; done
for f in "$here"/resources/calibration/*.csv; do [[ -f $f ]] && add fuzz_calibration "$f"; done
# Long inputs: a 40 000-character attribute, name, CSV field and header.
python3 - "$seeds" <<'PY'
import sys, pathlib
d = pathlib.Path(sys.argv[1])
long = "9" * 40000
(d / "fuzz_model_description" / "long_attr").write_text(
    '<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}" '
    f'generationDateAndTime="{long}-01-01T00:00:00Z" variableNamingConvention="structured">'
    '<CoSimulation modelIdentifier="m"/><ModelVariables>'
    f'<ScalarVariable name="{"a." * 20000}b" valueReference="0" causality="output"><Real/></ScalarVariable>'
    '</ModelVariables><ModelStructure/></fmiModelDescription>')
(d / "fuzz_csv" / "long_field").write_text("time," + "x" * 40000 + "\ns,-\n0," + long + "\n")
(d / "fuzz_csv" / "wide").write_text(",".join(f"c{i}" for i in range(5000)) + "\n" + ",".join("1" for _ in range(5000)) + "\n")
(d / "fuzz_calibration" / "long").write_text("# " + "k" * 40000 + "\nN_e,M\nrpm,Nm\n" + long + ",1\n")
PY

status=0
for t in "${targets[@]}"; do
  findings="$build_dir/findings/$t"
  corpus="$build_dir/corpus/$t"
  mkdir -p "$findings" "$corpus"
  echo "fuzz: $t for ${seconds} s"
  if ! (cd "$findings" && ASAN_OPTIONS="detect_leaks=1:halt_on_error=1" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
        "$build_dir/fuzz/$t" -max_total_time="$seconds" -max_len=200000 -timeout=10 -rss_limit_mb=2048 \
        -print_final_stats=1 "$corpus" "$seeds/$t" 2>"$findings/log.txt"); then
    echo "fuzz: $t FOUND A FAULT (see $findings/log.txt and $findings/crash-*)"
    tail -40 "$findings/log.txt"
    status=1
  else
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "$findings/log.txt" | tr '\n' ' '
    echo
  fi
done
exit $status
