#!/usr/bin/env bash
# Fails when an object/archive/shared library meant for any x86-64 contains AVX (VEX/EVEX-encoded)
# instructions outside the functions allowed to have them (the run-time dispatched kernels).
# Catches an -march flag or an ODR-merged AVX2 template copy leaking into portable code.
# Usage: check_portable_isa.sh FILE [allowed-function-regex]   (default: dense_avx2_fma)
set -euo pipefail
file="$1"
allowed="${2:-dense_avx2_fma}"
command -v objdump >/dev/null || { echo "objdump not found (Debian binutils)"; exit 77; }
bad="$(objdump -d --no-show-raw-insn "$file" | awk -v allowed="$allowed" '
  /^[0-9a-f]+ <.*>:$/ { fn = $2; next }
  /^ *[0-9a-f]+:\t/ {
    split($0, parts, "\t"); insn = parts[2]; split(insn, w, " "); m = w[1]
    if ((m ~ /^v/ && m !~ /^ver[rw]$/) || insn ~ /%[yz]mm/) {
      if (fn !~ allowed) { count[fn]++ }
    }
  }
  END { for (f in count) printf "%s: %d AVX instructions\n", f, count[f] }')"
if [ -n "$bad" ]; then
  echo "$file: AVX code outside the dispatched kernels (not portable to every x86-64):"
  echo "$bad"
  exit 1
fi
echo "$file: portable (AVX only in functions matching '$allowed')"
