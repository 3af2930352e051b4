#!/usr/bin/env python3
"""Airpath and emissions KPIs of a `dieselmpc paper` output folder, from its runs/*.csv time series:
actuator-limit time, step/ramp plateau offsets, the idle limit cycle, cumulative NOx and average soot.
The idle definitions are kpi::idle_oscillation's (lib/kpi idle.hpp), written again here as a second implementation
(idle speed = the window's 2 % speed quantile, the value of rank floor(0.02 (n - 1)) sorted, not its least speed;
idle = within 10 rpm of it, either side, for >= 3 s, first second skipped; sustained oscillation = >= 10 successive
reversals of direction, every move > 0.25 %-point, counted per reversal), the vendor-plant test's; limits EGR
0/100 %, VGT 20/100 %). Idle figures are meaningful for the cycles only (the step/ramp has no idle).
Used for the figures of docs/vendor_plant.md:  python3 airpath_kpis.py OUT_DIR [emissions]"""
import csv, sys, os, glob
def load(p):
    with open(p) as f:
        r = csv.reader(f); names = next(r); next(r)
        cols = {n: [] for n in names}
        for row in r:
            for n, v in zip(names, row):
                try: cols[n].append(float(v))
                except ValueError: cols[n].append(float('nan'))
    return cols
def analyse(path, warm, egr_lim=(0, 100), vgt_lim=(20, 100), fuel_max=150.0):
    c = load(path); t = c['time']; idx = [i for i, x in enumerate(t) if x >= warm]
    ue, uv = c['mpc.u_egr'], c['mpc.u_vgt']
    atl = lambda u, lo, hi, i: u[i] <= lo + 0.5 or u[i] >= hi - 0.5
    n = len(idx)
    egr = sum(atl(ue, *egr_lim, i) for i in idx) / n * 100
    vgt = sum(atl(uv, *vgt_lim, i) for i in idx) / n * 100
    anyl = sum(atl(ue, *egr_lim, i) or atl(uv, *vgt_lim, i) for i in idx) / n * 100
    fuel_over = sum(c['w_inj_trg'][i] > fuel_max for i in idx) / n * 100
    dp = [c['plant.p_im'][i] - c['mpc.p_im_adj'][i] for i in idx]
    dx = [c['plant.chi_egr'][i] - c['mpc.chi_egr_adj'][i] for i in idx]
    rms = lambda v: (sum(x * x for x in v) / len(v)) ** 0.5
    # idle: N_e within 10 rpm of the idle speed (the 2 % quantile: one dip below idle does not move it) for at
    # least 3 s; skip the first second of each phase
    speeds = sorted(c['N_e'][i] for i in idx)
    n_idle = speeds[int(0.02 * (len(speeds) - 1))]
    segs, cur = [], []
    for i in idx:
        if abs(c['N_e'][i] - n_idle) <= 10: cur.append(i)
        else:
            if len(cur) >= 60: segs.append(cur)
            cur = []
    if len(cur) >= 60: segs.append(cur)
    idle_n = 0; osc = {'mpc.u_egr': 0, 'mpc.u_vgt': 0}; pp_e = pp_v = 0.0; mv = []
    for s in segs:
        s = s[20:]
        idle_n += len(s)
        for name in osc:  # sustained oscillation: >= 10 successive reversals, every move > 0.25 %-point
            u = c[name]; run = 0
            for k in range(len(s) - 2):
                d0 = u[s[k + 1]] - u[s[k]]; d1 = u[s[k + 2]] - u[s[k + 1]]
                if d0 * d1 < 0 and abs(d0) > 0.25 and abs(d1) > 0.25: run += 1; continue
                if run >= 10: osc[name] += run
                run = 0
            if run >= 10: osc[name] += run
        pp_e = max(pp_e, max(ue[i] for i in s) - min(ue[i] for i in s))
        pp_v = max(pp_v, max(uv[i] for i in s) - min(uv[i] for i in s))
        mv += [abs(ue[s[k + 1]] - ue[s[k]]) for k in range(len(s) - 1)]
    idle_s = idle_n * 0.05
    return dict(egr_limit_pct=egr, vgt_limit_pct=vgt, any_limit_pct=anyl, fuel_over_max_pct=fuel_over,
                p_im_err_rms=rms(dp), chi_err_rms=rms(dx), idle_s=idle_s,
                idle_egr_oscillating_pct=(100 * osc['mpc.u_egr'] / idle_n if idle_n else float('nan')),
                idle_vgt_oscillating_pct=(100 * osc['mpc.u_vgt'] / idle_n if idle_n else float('nan')),
                idle_pp_egr=pp_e, idle_pp_vgt=pp_v,
                idle_mean_abs_du_egr=(sum(mv) / len(mv) if mv else float('nan')),
                w_trg_max=max(c['w_inj_trg'][i] for i in idx), w_used_max=max(c['plant.w_inj_used'][i] for i in idx) if 'plant.w_inj_used' in c else float('nan'))
def plateaus(path, warm=30.0):
    c = load(path); t = c['time']; out = []
    for a, b in [(5, 10), (20, 25), (35, 40), (65, 70)]:
        ii = [i for i, x in enumerate(t) if warm + a <= x < warm + b]
        out.append((sum(c['plant.p_im'][i] - c['mpc.p_im_adj'][i] for i in ii) / len(ii),
                    sum(c['plant.chi_egr'][i] - c['mpc.chi_egr_adj'][i] for i in ii) / len(ii)))
    return out
if __name__ == '__main__':
    d = sys.argv[1]
    for p in sorted(glob.glob(os.path.join(d, 'runs', '*.csv'))):
        name = os.path.basename(p)[:-4]
        warm = 30.0 if name.startswith('step_ramp') else 100.0
        r = analyse(p, warm)
        print(name, ' '.join(f'{k}={v:.3g}' for k, v in r.items()))
        if name.startswith('step_ramp'):
            print('   plateaus (p_im - p_im_adj kPa, chi - chi_adj %):', ' '.join(f'({a:+.1f}, {b:+.1f})' for a, b in plateaus(p)))

def emissions(path, warm):
    c = load(path); t = c['time']
    cum = lambda n: sum(c[n][i] * (t[i] - t[i - 1]) for i in range(1, len(t)) if t[i] > warm)
    ii = [i for i in range(len(t)) if t[i] > warm]
    avg = lambda n: sum(c[n][i] for i in ii) / len(ii)
    return dict(nn_NOx=cum('nn.NOx'), nn_soot_avg=avg('nn.soot'), phys_NOx=cum('physics.NOx') if 'physics.NOx' in c else float('nan'),
                phys_soot_avg=avg('physics.soot') if 'physics.soot' in c else float('nan'))
def emissions_table(d):
    res = {}
    for p in sorted(glob.glob(os.path.join(d, 'runs', '*.csv'))):
        name = os.path.basename(p)[:-4]; sc, tu = name.split('_', 1) if not name.startswith('step_ramp') else ('step_ramp', name[10:])
        res[(sc, tu)] = emissions(p, 30.0 if sc == 'step_ramp' else 100.0)
    for (sc, tu), r in sorted(res.items()):
        b = res[(sc, 'baseline')]
        ch = lambda k: (r[k] / b[k] - 1) * 100 if b[k] else float('nan')
        print(f'{sc:9s} {tu:8s} NN NOx {r["nn_NOx"]:10.0f} ppm.s ({ch("nn_NOx"):+6.1f} %)  NN soot {r["nn_soot_avg"]:6.2f} % ({ch("nn_soot_avg"):+6.1f} %)'
              f'  phys NOx {r["phys_NOx"]:10.0f} ({ch("phys_NOx"):+6.1f} %)  phys soot {r["phys_soot_avg"]:6.2f} ({ch("phys_soot_avg"):+6.1f} %)')
if __name__ == '__main__' and len(sys.argv) > 2 and sys.argv[2] == 'emissions':
    emissions_table(sys.argv[1])
