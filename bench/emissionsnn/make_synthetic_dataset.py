#!/usr/bin/env python3
"""Writes a steady-state (306 rows) and a transient (12001 rows, 10 Hz) dataset of the paper's size
and column layout, from a made-up smooth relation, for timing `dieselmpc train` before the virtual
test cell (`dieselmpc dyno`) exists. NOT engine data: do not train shipped weights on it.

Usage: make_synthetic_dataset.py OUT_DIR [seed]"""
import math
import os
import random
import sys


def row(rng, steady, t):
    n = rng.uniform(800, 2200)
    w = rng.uniform(10, 180)  # fuel mg/stroke
    egr = min(60.0, max(0.0, rng.gauss(25, 12)))
    vgt = min(100.0, max(10.0, rng.gauss(55, 15)))
    q_main = w * 1.18 * 0.95
    q_pilot = 1.5 if steady else max(0.0, rng.gauss(1.5, 0.5))
    p_rail = 60 + 0.45 * w + 0.02 * (n - 800)
    soi = 2 + 0.004 * (n - 800) + 0.02 * w
    m_e = 8.5 * w - 40 + rng.gauss(0, 5)
    p_im = 100 + 0.9 * w * (100 - vgt) / 60 + 0.03 * (n - 800)
    p_em = p_im * (1.1 + 0.004 * (100 - vgt))
    maf = (p_im / 100) * n / 40 * (1 - egr / 120)
    nox = 150 + 6 * w * math.exp(-egr / 30) * (1 + 0.02 * soi) + 0.05 * (p_rail - 60) * w / 10
    soot = 0.5 + 0.04 * w * (1 + egr / 40) * math.exp(-(p_rail - 60) / 120) * (1 + (vgt - 55) / 150)
    if not steady:
        nox += rng.gauss(0, 15)
        soot += rng.gauss(0, 0.1)
    return [t, p_rail, soi, q_main, q_pilot, m_e, n, p_im, p_em, maf, egr, vgt, nox, max(0.0, soot)]


def main():
    out = sys.argv[1]
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    rng = random.Random(seed)
    os.makedirs(out, exist_ok=True)
    names = "time,p_rail,soi_main,q_main,q_pilot,M_e,N_e,p_im,p_em,maf,u_egr,u_vgt,NOx,soot"
    units = "s,MPa,deg,mm3/stroke,mm3/stroke,N.m,rpm,kPa,kPa,g/s,%,%,ppm,%"
    for name, n, steady in (("steady_state.csv", 306, True), ("transient.csv", 12001, False)):
        with open(os.path.join(out, name), "w") as f:
            f.write("# synthetic data from bench/emissionsnn/make_synthetic_dataset.py (not engine data)\n")
            f.write(names + "\n" + units + "\n")
            for i in range(n):
                f.write(",".join("%.6g" % v for v in row(rng, steady, 0.1 * i)) + "\n")


if __name__ == "__main__":
    main()
