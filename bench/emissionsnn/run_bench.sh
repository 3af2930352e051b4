#!/usr/bin/env bash
# EmissionsNN benchmark, C++ and (if importable) PyTorch on the same machine, as ratios.
# Usage: bench/emissionsnn/run_bench.sh [build-dir]     (default: build)
# Prints a Markdown table; the machine's load is printed too, since a shared host skews wall times
# (CPU time is the figure to compare then).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
build="${1:-$here/../../build}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
echo "load: $(cut -d' ' -f1-3 /proc/loadavg); cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2)"
"$build/bench/emissionsnn/bench_emissionsnn" --benchmark_format=json >"$tmp/cpp.json" 2>/dev/null
"$build/bench/emissionsnn/bench_emissionsnn_train_portable" --benchmark_format=json >"$tmp/portable.json" 2>/dev/null
torch_ok=0
py=""
for cand in python3 /usr/bin/python3; do  # Debian's python3-torch lives in the system interpreter
  if "$cand" -c "import torch" 2>/dev/null; then py="$cand"; break; fi
done
if [ -n "$py" ]; then
  "$py" "$here/bench_pytorch.py" --threads 1 >"$tmp/torch1.json" && torch_ok=1
  "$py" "$here/bench_pytorch.py" --threads "$(nproc)" >"$tmp/torchN.json" || true
  blas="$("$py" -c 'import torch, re, os; p=os.path.dirname(torch.__file__)+"/lib/libtorch_cpu.so"; print(p)' 2>/dev/null)"
  [ -f "$blas" ] && echo "PyTorch libtorch_cpu BLAS: $(ldd "$blas" | grep -Eo 'lib(open)?blas[^ ]*|libmkl[^ ]*' | sort -u | tr '\n' ' ') -> $(readlink -f "$(ldd "$blas" | awk '/libblas/{print $3}')" 2>/dev/null)"
fi
python3 - "$tmp" "$torch_ok" <<'PY'
import json, sys, os
tmp, torch_ok = sys.argv[1], sys.argv[2] == "1"
def bm(path):
    d = json.load(open(path))
    out = {}
    for b in d["benchmarks"]:
        scale = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        out[b["name"].split("/iterations")[0]] = (b["real_time"] * scale, b["cpu_time"] * scale)
    return out
c, p = bm(f"{tmp}/cpp.json"), bm(f"{tmp}/portable.json")
rows = [("inference, 1 sample, generic kernel", c["BM_Inference/generic"], "us"),
        ("inference, 1 sample, AVX2+FMA kernel", c["BM_Inference/avx2_fma"], "us"),
        ("training epoch (14000 rows, batch 40), dispatched GEMM (best kernel of this CPU)", c["BM_TrainEpoch"], "s"),
        ("training epoch, baseline x86-64 GEMM only", p["BM_TrainEpoch"], "s"),
        ("load + check weights file (2.2 MB)", c["BM_LoadWeights"], "ms")]
f = {"us": 1e6, "s": 1.0, "ms": 1e3}
print("| measurement | wall | CPU |\n|---|---:|---:|")
for name, (w, cpu), u in rows:
    print(f"| {name} | {w*f[u]:.4g} {u} | {cpu*f[u]:.4g} {u} |")
print(f"\nAVX2/generic inference speed-up (CPU time): {c['BM_Inference/generic'][1]/c['BM_Inference/avx2_fma'][1]:.2f}x; "
      f"native/portable trainer: {p['BM_TrainEpoch'][1]/c['BM_TrainEpoch'][1]:.2f}x")
if torch_ok:
    for tag in ("torch1", "torchN"):
        path = f"{tmp}/{tag}.json"
        if not os.path.exists(path) or os.path.getsize(path) == 0: continue
        t = json.load(open(path))
        print(f"\nPyTorch {t['torch']}, {t['threads']} thread(s), CPU capability {t['cpu_capability']}; "
              + "; ".join(t["blas"]))
        print("| measurement | PyTorch wall / CPU | dieselmpc wall / CPU | ratio PyTorch/dieselmpc (wall / CPU) |\n|---|---:|---:|---:|")
        ci, cic = (v * 1e6 for v in c["BM_Inference/avx2_fma"])
        print(f"| inference, 1 sample | {t['inference_median_us']:.1f} / {t['inference_cpu_us']:.1f} us | {ci:.1f} / {cic:.1f} us | "
              f"{t['inference_median_us']/ci:.2f} / {t['inference_cpu_us']/cic:.2f} |")
        ce, cec = c["BM_TrainEpoch"]
        for key, label in (("epoch_manual", "training epoch, manual loop"), ("epoch_dataloader", "training epoch, DataLoader")):
            print(f"| {label} | {t[key+'_s']:.2f} / {t[key+'_cpu_s']:.2f} s | {ce:.3f} / {cec:.3f} s | "
                  f"{t[key+'_s']/ce:.1f} / {t[key+'_cpu_s']/cec:.1f} |")
else:
    print("\n(PyTorch not importable: install Debian python3-torch for the side-by-side figures)")
PY
