#!/usr/bin/env python3
"""compare_runs.py REF.csv RUN.csv [WARMUP_S]: the closed-loop tolerance study of issue 16 item 2.

Both files are run CSVs of `dieselmpc paper` (runs/<scenario>_<tuning>.csv) on the same communication grid.
Prints, after the warm-up (default 100 s, as the KPIs), the RMS, 99th-percentile and largest pointwise
difference of RUN against REF (the tightest run) in p_im [kPa], the EGR fraction chi_egr [%-points] and NOx
[ppm] (the NN's and the physics model's), and the relative change of cumulative NOx and of mean soot."""
import csv
import math
import sys

COLUMNS = [("p_im", "kPa"), ("chi_egr", "%-pt"), ("nn.NOx", "ppm"), ("physics.NOx", "ppm")]


def load(path):
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    head = rows[0]
    data = []
    for r in rows[1:]:
        try:
            data.append([float(v) if v else math.nan for v in r])
        except ValueError:
            continue  # the unit row
    return head, data


def find(head, name):
    for cand in (name, "plant." + name):
        if cand in head:
            return head.index(cand)
    hits = [i for i, h in enumerate(head) if h.endswith("." + name) or h == name]
    if not hits:
        raise SystemExit(f"no column {name!r} in {', '.join(head)}")
    return hits[0]


def main():
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    warmup = float(sys.argv[3]) if len(sys.argv) > 3 else 100.0
    (hr, ref), (hg, got) = load(sys.argv[1]), load(sys.argv[2])
    if len(ref) != len(got):
        raise SystemExit(f"different lengths: {len(ref)} and {len(got)} rows")
    t = find(hr, "time")
    keep = [k for k in range(len(ref)) if ref[k][t] >= warmup]
    for name, unit in COLUMNS:
        try:
            i, j = find(hr, name), find(hg, name)
        except SystemExit:
            continue
        d = sorted(abs(got[k][j] - ref[k][i]) for k in keep)
        rms = math.sqrt(sum(x * x for x in d) / len(d))
        p99 = d[int(0.99 * (len(d) - 1))]
        print(f"{name:12s} RMS {rms:10.4g}  p99 {p99:10.4g}  max {d[-1]:10.4g} {unit}")
    for name in ("nn.NOx", "nn.soot", "physics.NOx", "physics.soot"):
        try:
            i, j = find(hr, name), find(hg, name)
        except SystemExit:
            continue
        a = sum(ref[k][i] for k in keep)
        b = sum(got[k][j] for k in keep)
        print(f"{name:12s} sum/mean change {100 * (b - a) / abs(a):+.4f} %")


main()
