/* VendorEngine: a 7.2 L six-cylinder heavy-duty diesel engine as an FMI 2.0 Co-Simulation FMU, written the
 * way an engine supplier delivers one: plain C against the FMI 2.0 standard headers only (nothing from this
 * project's FMU layer or its DieselAirpath physics), a hand-written modelDescription.xml, a fixed-step
 * solver inside fmi2DoStep. It is the second plant of the test suite (issue 14 item 5): same inputs and
 * outputs (names, units) as DieselAirpath, a different engine and a different airpath model.
 *
 * Model (equations and parameter sources: docs/vendor_plant.md):
 *   8 states  p_im, p_em [Pa], omega_tc [rad/s], F_im, F_em (burned-gas mass fractions), T_em [K]
 *             (exhaust-manifold thermal lag), a_egr, a_vgt (first-order actuator positions, fraction)
 *   intake    isothermal filling/emptying at the mixing temperature of charge-air-cooler and EGR-cooler outlets
 *   exhaust   filling/emptying at T_em; T_em lags the cylinder-out temperature (manifold wall heat capacity)
 *   compressor parabolic speed lines in corrected flow and pressure ratio with an inlet loss, efficiency quadratic
 *             in flow and speed
 *   turbine   compressible-nozzle flow through the VGT's effective area (choked below the critical ratio),
 *             back pressure of the aftertreatment, efficiency parabolic in blade-speed ratio
 *   EGR       compressible-orifice flow through a tabulated valve area, one-way (reed) valve, cooler
 *   cylinder  volumetric-efficiency map, burned-gas balance, indicated-efficiency map, Chen-Flynn friction
 *   ECU       rail pressure / main timing / pilot maps over (N_e, fuel); boost-compensated smoke limiter (LDA)
 *   solver    classic 4th-order Runge-Kutta, fixed internal step (parameter solver_step), equal sub-steps per
 *             communication step; initialization: the steady state of the held inputs (Newton on the dynamic
 *             states along the model's trajectory). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2/fmi2Functions.h"

#define GUID "{5e0a7c2d-91b4-4c3e-b7a8-vendorengine72}"
#define PI 3.14159265358979323846

/* ------------------------------------------------------------------------------------------------ */
/* Value references (Real)                                                                          */
enum {
  /* inputs */
  VR_N_E = 0, VR_W_INJ = 1, VR_U_EGR = 2, VR_U_VGT = 3,
  /* outputs */
  VR_P_IM = 10, VR_P_EM, VR_CHI_EGR, VR_MAF, VR_W_EGR, VR_LAMBDA_O, VR_X_O_IM, VR_T_EM, VR_N_T, VR_M_E,
  VR_P_RAIL, VR_SOI_MAIN, VR_Q_MAIN, VR_Q_PILOT, VR_T_1, VR_X_R, VR_X_OE, VR_X_OEM, VR_W_EO, VR_W_F, VR_T_E,
  VR_N_E_USED, VR_W_INJ_USED, VR_W_INJ_REQUESTED, VR_W_INJ_SMOKE_MAX, VR_U_EGR_EFF, VR_U_VGT_EFF,
  VR_OUT_END,
  /* parameters */
  VR_SOLVER_STEP = 100, VR_P_AMB = 101, VR_T_AMB = 102, VR_TAU_EGR = 103, VR_TAU_VGT = 104
};
/* Boolean value references */
enum { VRB_SMOKE_LIMITER = 0, VRB_SMOKE_LIMITER_ACTIVE = 1 };

/* Declared input ranges (modelDescription.xml): outside them the input is clamped with one warning per excursion. */
static const double kInMin[4] = {500.0, 0.0, 0.0, 0.0};
static const double kInMax[4] = {2500.0, 150.0, 100.0, 100.0};
static const char* const kInName[4] = {"N_e", "w_inj", "u_egr", "u_vgt"};
/* Parameter ranges */
#define SOLVER_STEP_MIN 1e-4
#define SOLVER_STEP_MAX 2e-3

/* ------------------------------------------------------------------------------------------------ */
/* Engine data                                                                                      */
#define N_CYL 6
#define V_D 7.2e-3          /* displacement [m3] (bore 107 mm, stroke 133.5 mm) */
#define STROKE 0.1335       /* [m] */
#define R_C 17.0            /* compression ratio */
#define V_IM 0.018          /* intake manifold + charge-air cooler volume [m3] */
#define V_EM 0.011          /* exhaust manifold volume [m3] */
#define R_AIR 287.0
#define CP_AIR 1005.0
#define GAMMA_AIR 1.4
#define R_EXH 287.0
#define CP_EXH 1150.0
#define GAMMA_EXH 1.33
#define Q_HV 42.9e6         /* lower heating value of diesel [J/kg] */
#define AFR_ST 14.57        /* stoichiometric air/fuel mass ratio */
#define X_O_AIR 0.2314      /* O2 mass fraction of air */
#define RHO_FUEL 0.832      /* [mg/mm3] */
#define T_COOLANT 363.0     /* engine coolant, EGR cooler sink [K] */
#define EPS_CAC 0.85        /* charge-air cooler effectiveness */
#define EPS_EGRC 0.80       /* EGR cooler effectiveness */
#define TAU_T_EM 1.5        /* exhaust manifold thermal time constant [s] */
#define XI_EM 0.94          /* exhaust manifold: fraction of (T_e - T_amb) left after wall heat loss */
/* turbocharger */
#define J_TC 1.1e-4         /* rotor inertia [kg m2] */
#define OMEGA_REF 15000.0   /* compressor map reference speed [rad/s] (143 krpm) */
#define B_TC 2.0e-7         /* bearing friction [N m s] */
#define ETA_TC_MECH 0.95
#define R_TURB 0.030        /* turbine wheel radius [m] */
#define A_VGT_MAX 1.4e-3    /* VGT effective nozzle area fully open [m2] */
#define A_VGT_MIN_FRAC 0.22 /* effective area at the closed stop, fraction of A_VGT_MAX */
#define K_AT 9.0e4          /* aftertreatment back pressure p_at - p_amb = K_AT W_t^2 [Pa/(kg/s)^2] */
/* EGR */
#define A_EGR_MAX 8.0e-4    /* valve effective area fully open [m2] */

typedef struct {
  double N_e, w_req, u_egr, u_vgt; /* clamped inputs */
} Inputs;

enum { X_P_IM, X_P_EM, X_OMEGA, X_F_IM, X_F_EM, X_T_EM, X_A_EGR, X_A_VGT, NX };

typedef struct {
  double p_amb, T_amb, tau_egr, tau_vgt;
  int smoke_limiter;
} Params;

/* Everything the model computes from a state and the inputs. */
typedef struct {
  double dx[NX];
  double W_c, W_egr, W_ei, W_f, W_eo, W_t, T_im, T_eo, T_1, x_r, lambda_O, x_O_im, X_Oe, X_Oem, M_e;
  double w_used, w_smoke_max, p_rail, soi, q_pilot, q_main;
  int smoke_active;
} Eval;

/* ------------------------------------------------------------------------------------------------ */
/* Tables (ECU maps and the EGR valve characteristic), bilinear / linear, clamped at the edges.      */
#define NMAP_N 5
#define NMAP_W 7
static const double kMapN[NMAP_N] = {500, 1000, 1500, 2000, 2500};
static const double kMapW[NMAP_W] = {0, 25, 50, 75, 100, 125, 150};
/* rail pressure [MPa] */
static const double kRail[NMAP_N][NMAP_W] = {
    {45, 55, 68, 80, 92, 102, 110},   {50, 65, 82, 98, 112, 124, 134}, {55, 75, 96, 115, 132, 146, 158},
    {60, 85, 108, 128, 146, 162, 175}, {65, 92, 116, 138, 158, 175, 190}};
/* main injection timing [deg BTDC]: advanced with speed, retarded with load (NOx) */
static const double kSoi[NMAP_N][NMAP_W] = {
    {1.0, 2.0, 2.5, 2.5, 2.0, 1.5, 1.0}, {3.0, 4.0, 4.5, 4.0, 3.5, 3.0, 2.5}, {5.0, 6.0, 6.5, 6.0, 5.5, 5.0, 4.5},
    {7.0, 8.0, 8.5, 8.0, 7.5, 7.0, 6.5}, {8.5, 9.5, 10.0, 9.5, 9.0, 8.5, 8.0}};
/* pilot quantity [mm3/stroke]: largest at light load (noise), faded out towards full load */
static const double kPilot[NMAP_N][NMAP_W] = {
    {1.5, 2.5, 2.2, 1.8, 1.4, 1.0, 0.8}, {1.5, 2.5, 2.2, 1.8, 1.4, 1.0, 0.8}, {1.2, 2.2, 2.0, 1.6, 1.2, 0.8, 0.6},
    {1.0, 2.0, 1.8, 1.4, 1.0, 0.6, 0.4}, {0.8, 1.6, 1.4, 1.0, 0.6, 0.4, 0.0}};
/* smoke limiter: lambda_min(N_e) of the boost-compensated full-load stop */
static const double kSmokeLambdaMin[NMAP_N] = {1.20, 1.15, 1.12, 1.12, 1.15};
/* ECU's volumetric-efficiency estimate for the air charge (fresh air assumed: EGR closes on the limiter) */
static const double kEcuEtaV[NMAP_N] = {0.88, 0.90, 0.91, 0.90, 0.88};
/* EGR valve: effective area fraction over the position (poppet valve, progressive opening) */
#define NEGR 11
static const double kEgrArea[NEGR] = {0.0, 0.03, 0.09, 0.17, 0.27, 0.38, 0.50, 0.62, 0.74, 0.86, 1.0};

static double clampd(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

static double interp1(const double* xs, const double* ys, int n, double x) {
  int i;
  if (x <= xs[0]) return ys[0];
  if (x >= xs[n - 1]) return ys[n - 1];
  for (i = 0; i < n - 2 && x > xs[i + 1]; ++i) {}
  return ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i]);
}

static double interp2(const double m[NMAP_N][NMAP_W], double N, double w) {
  double rows[NMAP_N];
  int i;
  for (i = 0; i < NMAP_N; ++i) rows[i] = interp1(kMapW, m[i], NMAP_W, w);
  return interp1(kMapN, rows, NMAP_N, N);
}

static double egr_area_fraction(double a) { /* table at positions 0, 0.1, ..., 1 */
  const double x = 10.0 * clampd(a, 0.0, 1.0);
  const int i = x >= NEGR - 1 ? NEGR - 2 : (int)x;
  return kEgrArea[i] + (kEgrArea[i + 1] - kEgrArea[i]) * (x - i);
}

/* ------------------------------------------------------------------------------------------------ */
/* Physics                                                                                          */

/* Compressible orifice flow function Psi(pr), pr = downstream/upstream <= 1, choked below the critical ratio;
 * linear between pr = 0.97 and 1 (the exact function has an infinite slope at 1, which makes the filling
 * equations stiff for an explicit solver; the error there is below 2 % of the flow). */
static double psi_flow(double pr, double g) {
  const double pr_lin = 0.97;
  const double pr_crit = pow(2.0 / (g + 1.0), g / (g - 1.0));
  double p;
  if (pr >= 1.0) return 0.0;
  if (pr > pr_lin) return psi_flow(pr_lin, g) * (1.0 - pr) / (1.0 - pr_lin);
  p = pr < pr_crit ? pr_crit : pr;
  return sqrt(2.0 * g / (g - 1.0) * (pow(p, 2.0 / g) - pow(p, (g + 1.0) / g)));
}

/* Compressor: parabolic speed lines in corrected quantities, PR(W, n) = 1 + a n^2 (1 - (W/W_max(n))^2) - k_in W^2
 * (k_in: the air filter and the stationary wheel's loss, so that a stopped rotor is a flow restriction),
 * solved for the flow at the given pressure ratio; zero flow beyond the shut-off ratio 1 + a n^2. Returns the
 * mass flow [kg/s], the outlet temperature [K] and the absorbed power [W]. */
static void compressor(double omega, double p_out, const Params* P, double* W, double* T_out, double* power) {
  const double a = 2.62, k_in = 0.19, q0 = 1e-4;
  const double theta = P->T_amb / 298.0, delta = P->p_amb / 101300.0;
  const double n = omega / (OMEGA_REF * sqrt(theta));
  const double pr = p_out / P->p_amb;
  const double w_max = 0.08 + 0.55 * n; /* corrected [kg/s] */
  const double q = (1.0 + a * n * n - pr) / (a * n * n / (w_max * w_max) + k_in);
  double w_corr, phi, eta, k, dh;
  /* sqrt regularised near shut-off (q -> 0, infinite slope), flow zero beyond it */
  w_corr = q >= q0 ? sqrt(q) : sqrt(q0) + (q - q0) / (2.0 * sqrt(q0));
  if (w_corr < 0.0) w_corr = 0.0;
  *W = w_corr * delta / sqrt(theta);
  phi = w_corr / w_max;
  eta = clampd(0.76 - 0.45 * (phi - 0.62) * (phi - 0.62) - 0.15 * (n - 0.7) * (n - 0.7), 0.35, 0.78);
  k = (GAMMA_AIR - 1.0) / GAMMA_AIR;
  dh = pow(pr > 1e-3 ? pr : 1e-3, k) - 1.0;
  if (dh >= 0.0) {
    *T_out = P->T_amb * (1.0 + dh / eta);
    *power = *W * CP_AIR * P->T_amb * dh / eta;
  } else { /* suction through the wheel at idle: a little windmilling power, no heating */
    *T_out = P->T_amb;
    *power = *W * CP_AIR * P->T_amb * dh * eta;
  }
}

/* Turbine: nozzle flow through the VGT's effective area into the aftertreatment's back pressure
 * p_at = p_amb + K_AT W_t^2 (solved by fixed-point iteration, 3 passes are plenty), efficiency parabolic in the
 * blade-speed ratio with a peak that depends on the vane position. */
static void turbine(double omega, double p_em, double T_em, double a_vgt, const Params* P, double* W, double* power,
                    double* torque) {
  const double area = A_VGT_MAX * (A_VGT_MIN_FRAC + (1.0 - A_VGT_MIN_FRAC) * clampd(a_vgt, 0.0, 1.0));
  const double k = (GAMMA_EXH - 1.0) / GAMMA_EXH;
  double p_at = P->p_amb, w = 0.0, pr, dh, c_s, bsr, b, eta_max, eta;
  int it;
  for (it = 0; it < 3; ++it) {
    pr = p_at / p_em;
    w = area * p_em / sqrt(R_EXH * T_em) * psi_flow(pr, GAMMA_EXH);
    p_at = P->p_amb + K_AT * w * w;
  }
  pr = clampd(p_at / p_em, 1e-3, 1.0);
  dh = 1.0 - pow(pr, k);
  c_s = sqrt(2.0 * CP_EXH * T_em * dh);
  bsr = c_s > 1.0 ? omega * R_TURB / c_s : 0.0;
  b = bsr / 0.65;
  eta_max = 0.70 - 0.6 * (a_vgt - 0.65) * (a_vgt - 0.65);
  eta = clampd(eta_max * (2.0 * b - b * b), 0.0, 0.8);
  *W = w;
  *power = w * CP_EXH * T_em * eta * dh;
  /* torque = power / omega, written so that it stays finite at omega = 0 (a stopped rotor still gets torque,
   * which spins it up at idle): eta / omega = eta_max (2 - b) R_TURB / (0.65 c_s) */
  *torque = (b < 2.0 && c_s > 1.0) ? w * CP_EXH * T_em * dh * eta_max * (2.0 - b) * R_TURB / (0.65 * c_s) : 0.0;
}

/* The ECU's injected fuel: the request, cut by the boost-compensated smoke limiter (LDA): the largest fuel
 * whose lambda on the estimated fresh-air charge rho_im(p_im, T_im) eta_v,ECU(N) V_d/n_cyl is lambda_min(N). */
static double smoke_limit_mg(double N, double p_im, double T_im) {
  const double charge_kg = p_im / (R_AIR * T_im) * interp1(kMapN, kEcuEtaV, NMAP_N, N) * V_D / N_CYL;
  return 1e6 * charge_kg / (AFR_ST * interp1(kMapN, kSmokeLambdaMin, NMAP_N, N));
}

static void evaluate(const double* x, const Inputs* u, const Params* P, Eval* e) {
  const double p_im = x[X_P_IM] > 5e3 ? x[X_P_IM] : 5e3;
  const double p_em = x[X_P_EM] > 5e3 ? x[X_P_EM] : 5e3;
  const double omega = x[X_OMEGA] > 0.0 ? x[X_OMEGA] : 0.0;
  const double F_im = clampd(x[X_F_IM], 0.0, 1.0), F_em = clampd(x[X_F_EM], 0.0, 1.0);
  const double T_em = x[X_T_EM] > 250.0 ? x[X_T_EM] : 250.0;
  const double a_egr = clampd(x[X_A_EGR], 0.0, 1.0), a_vgt = clampd(x[X_A_VGT], 0.0, 1.0);
  const double N = u->N_e, n_k = N / 1000.0;
  double T_c, P_c, P_t, M_t, T_cac, T_egr, eta_v, burned, F_eo, fex, eta_ig, lam, p_max, c_m, fmep, work_ig, work_p;
  double omega_eff, pr_egr;

  compressor(omega, p_im, P, &e->W_c, &T_c, &P_c);
  /* EGR: one-way valve from the exhaust to the intake manifold through the cooler */
  pr_egr = p_im / p_em;
  e->W_egr = pr_egr < 1.0 ? A_EGR_MAX * egr_area_fraction(a_egr) * p_em / sqrt(R_EXH * T_em) * psi_flow(pr_egr, GAMMA_EXH)
                          : 0.0;
  T_cac = T_c - EPS_CAC * (T_c - (P->T_amb + 15.0));
  T_egr = T_em - EPS_EGRC * (T_em - T_COOLANT);
  e->T_im = (e->W_c * T_cac + e->W_egr * T_egr + 1e-4 * P->T_amb) / (e->W_c + e->W_egr + 1e-4);

  /* cylinder: volumetric efficiency map (speed, pressure ratio across the engine) */
  eta_v = 0.86 + 0.06 * n_k - 0.02 * n_k * n_k - 0.03 * (p_em / p_im - 1.0);
  eta_v = clampd(eta_v, 0.6, 0.95);
  e->W_ei = eta_v * p_im * V_D * N / (120.0 * R_AIR * e->T_im);

  e->w_smoke_max = smoke_limit_mg(N, p_im, e->T_im);
  e->w_used = u->w_req;
  e->smoke_active = 0;
  if (P->smoke_limiter && e->w_used > e->w_smoke_max) {
    e->w_used = e->w_smoke_max;
    e->smoke_active = 1;
  }
  e->W_f = 1e-6 * e->w_used * N_CYL * N / 120.0;
  e->W_eo = e->W_ei + e->W_f;
  /* burned gas: what the intake brings plus fuel with its stoichiometric air (rich: everything burned) */
  burned = e->W_ei * F_im + e->W_f * (1.0 + AFR_ST);
  F_eo = e->W_eo > 0.0 ? clampd(burned / e->W_eo, 0.0, 1.0) : F_im;
  e->x_O_im = X_O_AIR * (1.0 - F_im);
  e->X_Oe = X_O_AIR * (1.0 - F_eo);
  e->X_Oem = X_O_AIR * (1.0 - F_em);
  e->lambda_O = e->W_f > 1e-9 ? e->W_ei * e->x_O_im / (e->W_f * AFR_ST * X_O_AIR) : 1000.0;
  if (e->lambda_O > 1000.0) e->lambda_O = 1000.0;
  lam = e->lambda_O;
  /* cylinder-out temperature: the exhaust's share of the fuel energy, rising with speed */
  fex = 0.29 + 0.025 * n_k;
  e->T_eo = e->T_im + fex * Q_HV * e->W_f / (CP_EXH * e->W_eo);
  e->x_r = clampd(pow(p_em / p_im, 1.0 / GAMMA_EXH) / R_C, 0.0, 0.2);
  e->T_1 = (1.0 - e->x_r) * e->T_im + e->x_r * e->T_eo;

  /* torque: indicated efficiency map (speed, load, lambda), pumping work, Chen-Flynn friction */
  eta_ig = 0.47 - 0.012 * (n_k - 1.3) * (n_k - 1.3) - 0.03 * (e->w_used / 150.0) * (e->w_used / 150.0);
  if (lam < 1.6) eta_ig *= 1.0 - 0.6 * (1.6 - lam) * (1.6 - lam);
  if (eta_ig < 0.0) eta_ig = 0.0;
  work_ig = eta_ig * Q_HV * 1e-6 * e->w_used * N_CYL;
  work_p = (p_em - p_im) * V_D;
  p_max = p_im * pow(R_C, 1.3) + 0.5e5 * e->w_used / 10.0; /* [Pa] */
  c_m = 2.0 * STROKE * N / 60.0;
  fmep = 1e5 * (0.25 + 0.004 * p_max / 1e5 + 0.06 * c_m + 0.004 * c_m * c_m);
  e->M_e = (work_ig - work_p - fmep * V_D) / (4.0 * PI);

  /* ECU maps */
  e->p_rail = interp2(kRail, N, e->w_used);
  e->soi = interp2(kSoi, N, e->w_used);
  e->q_pilot = interp2(kPilot, N, e->w_used);
  if (e->q_pilot > e->w_used / RHO_FUEL) e->q_pilot = e->w_used / RHO_FUEL;
  e->q_main = e->w_used / RHO_FUEL - e->q_pilot;

  turbine(omega, p_em, T_em, a_vgt, P, &e->W_t, &P_t, &M_t);

  /* state derivatives */
  e->dx[X_P_IM] = R_AIR * e->T_im / V_IM * (e->W_c + e->W_egr - e->W_ei);
  e->dx[X_F_IM] = R_AIR * e->T_im / (p_im * V_IM) * (e->W_egr * (F_em - F_im) - e->W_c * F_im);
  e->dx[X_P_EM] = R_EXH * T_em / V_EM * (e->W_eo - e->W_t - e->W_egr);
  e->dx[X_F_EM] = R_EXH * T_em / (p_em * V_EM) * e->W_eo * (F_eo - F_em);
  e->dx[X_T_EM] = (P->T_amb + XI_EM * (e->T_eo - P->T_amb) - T_em) / TAU_T_EM;
  omega_eff = omega > 1000.0 ? omega : 1000.0; /* compressor torque = power / speed, bounded at a stopped rotor */
  e->dx[X_OMEGA] = (ETA_TC_MECH * M_t - P_c / omega_eff - B_TC * omega) / J_TC;
  if (x[X_OMEGA] <= 0.0 && e->dx[X_OMEGA] < 0.0) e->dx[X_OMEGA] = 0.0;
  e->dx[X_A_EGR] = (u->u_egr / 100.0 - a_egr) / P->tau_egr;
  e->dx[X_A_VGT] = (u->u_vgt / 100.0 - a_vgt) / P->tau_vgt;
}

static void rk4_step(double* x, double h, const Inputs* u, const Params* P) {
  double k1[NX], k2[NX], k3[NX], k4[NX], xt[NX];
  Eval e;
  int i;
  evaluate(x, u, P, &e);
  memcpy(k1, e.dx, sizeof k1);
  for (i = 0; i < NX; ++i) xt[i] = x[i] + 0.5 * h * k1[i];
  evaluate(xt, u, P, &e);
  memcpy(k2, e.dx, sizeof k2);
  for (i = 0; i < NX; ++i) xt[i] = x[i] + 0.5 * h * k2[i];
  evaluate(xt, u, P, &e);
  memcpy(k3, e.dx, sizeof k3);
  for (i = 0; i < NX; ++i) xt[i] = x[i] + h * k3[i];
  evaluate(xt, u, P, &e);
  memcpy(k4, e.dx, sizeof k4);
  for (i = 0; i < NX; ++i) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
  /* physical bounds (fractions, positive speed) */
  x[X_F_IM] = clampd(x[X_F_IM], 0.0, 1.0);
  x[X_F_EM] = clampd(x[X_F_EM], 0.0, 1.0);
  x[X_A_EGR] = clampd(x[X_A_EGR], 0.0, 1.0);
  x[X_A_VGT] = clampd(x[X_A_VGT], 0.0, 1.0);
  if (x[X_OMEGA] < 0.0) x[X_OMEGA] = 0.0;
}

static int finite_state(const double* x) {
  int i;
  for (i = 0; i < NX; ++i)
    if (!isfinite(x[i])) return 0;
  return 1;
}

/* ------------------------------------------------------------------------------------------------ */
/* FMI instance                                                                                     */
typedef enum { Instantiated, InitMode, StepMode, Terminated, Failed } Phase;

typedef struct {
  Phase phase;
  double time;
  double in[4];      /* inputs as set */
  int excursion[4];  /* -1 below, +1 above the declared range, 0 inside: one warning per excursion */
  double x[NX];
  double solver_step;
  Params P;
} Core; /* everything fmi2GetFMUstate saves */

typedef struct {
  const fmi2CallbackFunctions* cb;
  char name[128];
  int logging;
  Core s;
  /* Initialization: the steady state of the current inputs and parameters, computed once when first needed
   * (an output read in Initialization Mode, or fmi2ExitInitializationMode) and kept while they are unchanged. */
  int init_valid;
  Core init_key;
} Comp;

#define STATE_MAGIC 0x56454e47u /* "VENG" */
typedef struct {
  unsigned magic;
  unsigned size;
  Core s;
} State;

static void logmsg(Comp* c, fmi2Status st, const char* cat, const char* fmt, ...) {
  char buf[600];
  va_list ap;
  if (!c || !c->cb || !c->cb->logger) return;
  if (st == fmi2OK && !c->logging) return;
  va_start(ap, fmt);
  vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  c->cb->logger(c->cb->componentEnvironment, c->name, st, cat, "%s", buf);
}

static fmi2Status illegal(Comp* c, const char* fn) {
  if (!c) return fmi2Error;
  logmsg(c, fmi2Error, "logStatusError", "VendorEngine: %s is not allowed in the current state", fn);
  return fmi2Error;
}

static void defaults(Core* s) {
  memset(s, 0, sizeof *s);
  s->phase = Instantiated;
  s->in[0] = 1200.0;
  s->in[1] = 60.0;
  s->in[2] = 0.0;
  s->in[3] = 60.0;
  s->solver_step = 1e-3;
  s->P.p_amb = 101300.0;
  s->P.T_amb = 298.0;
  s->P.tau_egr = 0.06;
  s->P.tau_vgt = 0.20;
  s->P.smoke_limiter = 1;
}

/* The inputs the model sees: clamped into the declared ranges, one warning per excursion. */
static Inputs model_inputs(Comp* c, int warn) {
  double v[4];
  int i;
  Inputs u;
  for (i = 0; i < 4; ++i) {
    const int side = c->s.in[i] < kInMin[i] ? -1 : (c->s.in[i] > kInMax[i] ? 1 : 0);
    v[i] = clampd(c->s.in[i], kInMin[i], kInMax[i]);
    if (warn && side != 0 && side != c->s.excursion[i])
      logmsg(c, fmi2Warning, "logStatusWarning", "VendorEngine: input %s = %g is outside [%g, %g] at t = %g s; clamped",
             kInName[i], c->s.in[i], kInMin[i], kInMax[i], c->s.time);
    if (warn) c->s.excursion[i] = side;
  }
  u.N_e = v[0];
  u.w_req = v[1];
  u.u_egr = v[2];
  u.u_vgt = v[3];
  return u;
}

/* Steady state by Newton's method on the six states that have dynamics at constant actuator positions
 * (p_im, p_em, omega_tc, F_im, F_em, T_em; a_egr, a_vgt = the commands), scaled, with a forward-difference
 * Jacobian and a backtracking line search. Returns 1 when the scaled rates are below tol [1/s]. */
static const int kSteadyStates[6] = {X_P_IM, X_P_EM, X_OMEGA, X_F_IM, X_F_EM, X_T_EM};
static const double kSteadyScale[6] = {1e5, 1e5, 1e4, 1.0, 1.0, 1e3};

static double scaled_residual(const double* x, const Inputs* u, const Params* P, double* r) {
  Eval e;
  double worst = 0.0;
  int i;
  evaluate(x, u, P, &e);
  for (i = 0; i < 6; ++i) {
    r[i] = e.dx[kSteadyStates[i]] / kSteadyScale[i];
    if (!isfinite(r[i])) return INFINITY;
    if (fabs(r[i]) > worst) worst = fabs(r[i]);
  }
  return worst;
}

static int solve6(double A[6][6], double* b) { /* Gaussian elimination with partial pivoting; b := A^-1 b */
  int i, j, k, piv;
  for (k = 0; k < 6; ++k) {
    piv = k;
    for (i = k + 1; i < 6; ++i)
      if (fabs(A[i][k]) > fabs(A[piv][k])) piv = i;
    if (!(fabs(A[piv][k]) > 1e-300)) return 0;
    if (piv != k) {
      double t;
      for (j = 0; j < 6; ++j) { t = A[k][j]; A[k][j] = A[piv][j]; A[piv][j] = t; }
      t = b[k]; b[k] = b[piv]; b[piv] = t;
    }
    for (i = k + 1; i < 6; ++i) {
      const double f = A[i][k] / A[k][k];
      for (j = k; j < 6; ++j) A[i][j] -= f * A[k][j];
      b[i] -= f * b[k];
    }
  }
  for (k = 5; k >= 0; --k) {
    for (j = k + 1; j < 6; ++j) b[k] -= A[k][j] * b[j];
    b[k] /= A[k][k];
  }
  return 1;
}

static int newton_steady(double* x, const Inputs* u, const Params* P, double tol) {
  double r[6] = {0}, rt[6] = {0}, J[6][6], dz[6], xt[NX];
  double norm = scaled_residual(x, u, P, r);
  int it, i, j;
  for (it = 0; it < 40 && norm > tol; ++it) {
    for (j = 0; j < 6; ++j) { /* one-sided differences, one state at a time */
      const int sj = kSteadyStates[j];
      double dh = 1e-7 * kSteadyScale[j] * (1.0 + fabs(x[sj]) / kSteadyScale[j]);
      if ((sj == X_F_IM || sj == X_F_EM) && x[sj] + dh > 1.0) dh = -dh; /* stay inside [0, 1] */
      memcpy(xt, x, sizeof xt);
      xt[sj] += dh;
      if (!isfinite(scaled_residual(xt, u, P, rt))) return 0;
      for (i = 0; i < 6; ++i) J[i][j] = (rt[i] - r[i]) / (dh / kSteadyScale[j]);
    }
    for (i = 0; i < 6; ++i) dz[i] = -r[i];
    if (!solve6(J, dz)) return 0;
    { /* backtracking: the largest of 1, 1/2, ... that lowers the residual and keeps the state physical */
      double step = 1.0, nt = INFINITY;
      for (; step > 1e-4; step *= 0.5) {
        memcpy(xt, x, sizeof xt);
        for (i = 0; i < 6; ++i) xt[kSteadyStates[i]] += step * dz[i] * kSteadyScale[i];
        /* fractions projected onto [0, 1] (a rich steady state sits on F_em = 1), the rest must stay physical */
        xt[X_F_IM] = clampd(xt[X_F_IM], 0.0, 1.0);
        xt[X_F_EM] = clampd(xt[X_F_EM], 0.0, 1.0);
        if (xt[X_P_IM] < 2e4 || xt[X_P_EM] < 2e4 || xt[X_OMEGA] < 0.0 || xt[X_T_EM] < 250.0) continue;
        nt = scaled_residual(xt, u, P, rt);
        if (nt < norm) break;
      }
      if (!(nt < norm)) return 0;
      memcpy(x, xt, sizeof xt);
      memcpy(r, rt, sizeof r);
      norm = nt;
    }
  }
  return norm <= tol;
}

/* Initial state: the steady state of the held inputs. From a first guess, Newton is tried at once and then
 * after 0.5, 1, 2, 4, ... s of the model integrated at those inputs (each attempt from the trajectory's state,
 * which walks into the operating point's basin), to a residual of 1e-10/s (scaled rates); the integration alone
 * ends the search when the rates fall below 1e-8/s, at the latest after 300 s of model time. */
static int initialize_steady(Comp* c) {
  Inputs u = model_inputs(c, 1);
  double* x = c->s.x;
  const double h = c->s.solver_step;
  double r[6], x_newton[NX];
  long k = 0, next_try = 0, max_steps = (long)(300.0 / h);
  x[X_P_IM] = c->s.P.p_amb * (1.0 + 1.2 * u.w_req / 150.0 * u.N_e / 2500.0);
  x[X_P_EM] = x[X_P_IM] * 1.15;
  x[X_OMEGA] = 3000.0 + 9000.0 * u.w_req / 150.0 * u.N_e / 2500.0;
  x[X_F_IM] = 0.0;
  x[X_F_EM] = 0.3 * u.w_req / 150.0;
  x[X_T_EM] = 450.0 + 400.0 * u.w_req / 150.0;
  x[X_A_EGR] = u.u_egr / 100.0;
  x[X_A_VGT] = u.u_vgt / 100.0;
  for (;; ++k) {
    if (k == next_try) {
      memcpy(x_newton, x, sizeof x_newton);
      if (newton_steady(x_newton, &u, &c->s.P, 1e-10)) {
        memcpy(x, x_newton, sizeof x_newton);
        return 1;
      }
      next_try = k == 0 ? (long)(0.5 / h) : 2 * k;
    }
    if (k >= max_steps) return 1; /* slow convergence is not an error: the state is close and keeps settling */
    rk4_step(x, h, &u, &c->s.P);
    if (!finite_state(x)) return 0;
    if (k % 100 == 99 && scaled_residual(x, &u, &c->s.P, r) < 1e-8) return 1;
  }
}

static int same_setup(const Core* a, const Core* b) {
  return memcmp(a->in, b->in, sizeof a->in) == 0 && a->solver_step == b->solver_step &&
         memcmp(&a->P, &b->P, sizeof a->P) == 0;
}

/* The steady state for Initialization Mode, into c->s.x (recomputed only when inputs or parameters changed). */
static int ensure_initial(Comp* c) {
  if (c->init_valid && same_setup(&c->init_key, &c->s)) return 1;
  if (!initialize_steady(c)) return 0;
  c->init_valid = 1;
  c->init_key = c->s;
  return 1;
}

static double out_real(Comp* c, fmi2ValueReference vr, const Eval* e, const Inputs* u) {
  const double* x = c->s.x;
  switch (vr) {
    case VR_N_E: return c->s.in[0];
    case VR_W_INJ: return c->s.in[1];
    case VR_U_EGR: return c->s.in[2];
    case VR_U_VGT: return c->s.in[3];
    case VR_P_IM: return x[X_P_IM] / 1000.0;
    case VR_P_EM: return x[X_P_EM] / 1000.0;
    case VR_CHI_EGR: return e->W_egr + e->W_c > 1e-9 ? 100.0 * e->W_egr / (e->W_egr + e->W_c) : 0.0;
    case VR_MAF: return 1000.0 * e->W_c;
    case VR_W_EGR: return 1000.0 * e->W_egr;
    case VR_LAMBDA_O: return e->lambda_O;
    case VR_X_O_IM: return e->x_O_im;
    case VR_T_EM: return x[X_T_EM];
    case VR_N_T: return x[X_OMEGA] * 60.0 / (2.0 * PI);
    case VR_M_E: return e->M_e;
    case VR_P_RAIL: return e->p_rail;
    case VR_SOI_MAIN: return e->soi;
    case VR_Q_MAIN: return e->q_main;
    case VR_Q_PILOT: return e->q_pilot;
    case VR_T_1: return e->T_1;
    case VR_X_R: return e->x_r;
    case VR_X_OE: return e->X_Oe;
    case VR_X_OEM: return e->X_Oem;
    case VR_W_EO: return 1000.0 * e->W_eo;
    case VR_W_F: return 1000.0 * e->W_f;
    case VR_T_E: return e->T_eo;
    case VR_N_E_USED: return u->N_e;
    case VR_W_INJ_USED: return e->w_used;
    case VR_W_INJ_REQUESTED: return u->w_req;
    case VR_W_INJ_SMOKE_MAX: return e->w_smoke_max;
    case VR_U_EGR_EFF: return 100.0 * x[X_A_EGR];
    case VR_U_VGT_EFF: return 100.0 * x[X_A_VGT];
    case VR_SOLVER_STEP: return c->s.solver_step;
    case VR_P_AMB: return c->s.P.p_amb / 1000.0;
    case VR_T_AMB: return c->s.P.T_amb;
    case VR_TAU_EGR: return c->s.P.tau_egr;
    case VR_TAU_VGT: return c->s.P.tau_vgt;
    default: return NAN;
  }
}

static int known_real(fmi2ValueReference vr) {
  return vr <= VR_U_VGT || (vr >= VR_P_IM && vr < VR_OUT_END) || (vr >= VR_SOLVER_STEP && vr <= VR_TAU_VGT);
}

/* ------------------------------------------------------------------------------------------------ */
/* FMI 2.0 functions                                                                                */
const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean on, size_t n, const fmi2String cats[]) {
  Comp* c = (Comp*)comp;
  (void)n; (void)cats;
  if (!c) return fmi2Error;
  c->logging = on != fmi2False;
  return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean logging) {
  Comp* c;
  (void)resources; (void)visible;
  if (!cb || !cb->allocateMemory || !cb->freeMemory) return NULL;
  if (!name || !*name) {
    if (cb->logger) cb->logger(cb->componentEnvironment, "?", fmi2Error, "logStatusError", "VendorEngine: empty instance name");
    return NULL;
  }
  if (type != fmi2CoSimulation) {
    if (cb->logger)
      cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "VendorEngine: only Co-Simulation is supported");
    return NULL;
  }
  if (!guid || strcmp(guid, GUID) != 0) {
    if (cb->logger)
      cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "VendorEngine: GUID mismatch: got %s, expected %s",
                 guid ? guid : "(null)", GUID);
    return NULL;
  }
  c = (Comp*)cb->allocateMemory(1, sizeof(Comp));
  if (!c) return NULL;
  c->cb = cb;
  strncpy(c->name, name, sizeof c->name - 1);
  c->logging = logging != fmi2False;
  defaults(&c->s);
  return c;
}

void fmi2FreeInstance(fmi2Component comp) {
  Comp* c = (Comp*)comp;
  if (c) c->cb->freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) {
  Comp* c = (Comp*)comp;
  (void)tolDefined; (void)tol;
  if (!c) return fmi2Error;
  if (c->s.phase != Instantiated) return illegal(c, "fmi2SetupExperiment");
  if (!isfinite(start) || (stopDefined && !(stop >= start))) {
    logmsg(c, fmi2Error, "logStatusError", "VendorEngine: fmi2SetupExperiment: start %g / stop %g are not a time interval",
           start, stop);
    return fmi2Error;
  }
  c->s.time = start;
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
  Comp* c = (Comp*)comp;
  if (!c) return fmi2Error;
  if (c->s.phase != Instantiated) return illegal(c, "fmi2EnterInitializationMode");
  c->s.phase = InitMode;
  return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
  Comp* c = (Comp*)comp;
  if (!c) return fmi2Error;
  if (c->s.phase != InitMode) return illegal(c, "fmi2ExitInitializationMode");
  if (!ensure_initial(c)) {
    logmsg(c, fmi2Error, "logStatusError", "VendorEngine: no steady state found at N_e = %g rpm, w_inj = %g mg", c->s.in[0],
           c->s.in[1]);
    c->s.phase = Failed;
    return fmi2Error;
  }
  c->s.phase = StepMode;
  return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
  Comp* c = (Comp*)comp;
  if (!c) return fmi2Error;
  if (c->s.phase != StepMode) return illegal(c, "fmi2Terminate");
  c->s.phase = Terminated;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
  Comp* c = (Comp*)comp;
  if (!c) return fmi2Error;
  defaults(&c->s);
  c->init_valid = 0;
  return fmi2OK;
}

static int valid_vrs(Comp* c, const fmi2ValueReference vr[], size_t n, const char* fn, int (*known)(fmi2ValueReference)) {
  size_t i;
  if (n > 0 && !vr) {
    logmsg(c, fmi2Error, "logStatusError", "VendorEngine: %s: NULL value references", fn);
    return 0;
  }
  for (i = 0; i < n; ++i)
    if (!known(vr[i])) {
      logmsg(c, fmi2Error, "logStatusError", "VendorEngine: %s: unknown value reference %u", fn, (unsigned)vr[i]);
      return 0;
    }
  return 1;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
  Comp* c = (Comp*)comp;
  Inputs u;
  Eval e;
  size_t i;
  if (!c) return fmi2Error;
  if (c->s.phase == Failed) return illegal(c, "fmi2GetReal");
  if (!valid_vrs(c, vr, n, "fmi2GetReal", known_real)) return fmi2Error;
  if (n > 0 && !v) return illegal(c, "fmi2GetReal (NULL values)");
  if ((c->s.phase == Instantiated || c->s.phase == InitMode) && !ensure_initial(c))
    return illegal(c, "fmi2GetReal (no steady state at the current inputs)");
  u = model_inputs(c, 0);
  evaluate(c->s.x, &u, &c->s.P, &e);
  for (i = 0; i < n; ++i) v[i] = out_real(c, vr[i], &e, &u);
  return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
  Comp* c = (Comp*)comp;
  size_t i;
  const int init = c && (c->s.phase == Instantiated || c->s.phase == InitMode);
  if (!c) return fmi2Error;
  if (c->s.phase == Terminated || c->s.phase == Failed) return illegal(c, "fmi2SetReal");
  if (!valid_vrs(c, vr, n, "fmi2SetReal", known_real)) return fmi2Error;
  if (n > 0 && !v) return illegal(c, "fmi2SetReal (NULL values)");
  /* check everything first: a refused call changes nothing */
  for (i = 0; i < n; ++i) {
    if (vr[i] >= VR_P_IM && vr[i] < VR_OUT_END) {
      logmsg(c, fmi2Error, "logStatusError", "VendorEngine: fmi2SetReal: value reference %u is an output", (unsigned)vr[i]);
      return fmi2Error;
    }
    if (vr[i] >= VR_SOLVER_STEP && !init) {
      logmsg(c, fmi2Error, "logStatusError", "VendorEngine: fmi2SetReal: parameter %u is fixed after initialization",
             (unsigned)vr[i]);
      return fmi2Error;
    }
    if (!isfinite(v[i])) {
      logmsg(c, fmi2Error, "logStatusError", "VendorEngine: fmi2SetReal: %s = %g is not a finite number",
             vr[i] <= VR_U_VGT ? kInName[vr[i]] : "parameter", v[i]);
      return fmi2Error;
    }
    if ((vr[i] == VR_SOLVER_STEP && (v[i] < SOLVER_STEP_MIN || v[i] > SOLVER_STEP_MAX)) ||
        (vr[i] == VR_P_AMB && (v[i] < 60.0 || v[i] > 110.0)) || (vr[i] == VR_T_AMB && (v[i] < 240.0 || v[i] > 330.0)) ||
        ((vr[i] == VR_TAU_EGR || vr[i] == VR_TAU_VGT) && (v[i] < 0.01 || v[i] > 2.0))) {
      logmsg(c, fmi2Error, "logStatusError", "VendorEngine: fmi2SetReal: parameter (value reference %u) = %g is outside its range",
             (unsigned)vr[i], v[i]);
      return fmi2Error;
    }
  }
  for (i = 0; i < n; ++i) {
    switch (vr[i]) {
      case VR_SOLVER_STEP: c->s.solver_step = v[i]; break;
      case VR_P_AMB: c->s.P.p_amb = 1000.0 * v[i]; break;
      case VR_T_AMB: c->s.P.T_amb = v[i]; break;
      case VR_TAU_EGR: c->s.P.tau_egr = v[i]; break;
      case VR_TAU_VGT: c->s.P.tau_vgt = v[i]; break;
      default: c->s.in[vr[i]] = v[i]; break;
    }
  }
  return fmi2OK;
}

static int known_bool(fmi2ValueReference vr) { return vr == VRB_SMOKE_LIMITER || vr == VRB_SMOKE_LIMITER_ACTIVE; }

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
  Comp* c = (Comp*)comp;
  size_t i;
  if (!c) return fmi2Error;
  if (c->s.phase == Failed) return illegal(c, "fmi2GetBoolean");
  if (!valid_vrs(c, vr, n, "fmi2GetBoolean", known_bool)) return fmi2Error;
  for (i = 0; i < n; ++i) {
    if (vr[i] == VRB_SMOKE_LIMITER) {
      v[i] = c->s.P.smoke_limiter ? fmi2True : fmi2False;
    } else {
      double w;
      const fmi2ValueReference used = VR_W_INJ_USED, req = VR_W_INJ_REQUESTED;
      double wr;
      if (fmi2GetReal(comp, &used, 1, &w) != fmi2OK || fmi2GetReal(comp, &req, 1, &wr) != fmi2OK) return fmi2Error;
      v[i] = w < wr ? fmi2True : fmi2False;
    }
  }
  return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
  Comp* c = (Comp*)comp;
  size_t i;
  if (!c) return fmi2Error;
  if (!valid_vrs(c, vr, n, "fmi2SetBoolean", known_bool)) return fmi2Error;
  for (i = 0; i < n; ++i)
    if (vr[i] != VRB_SMOKE_LIMITER || !(c->s.phase == Instantiated || c->s.phase == InitMode)) {
      logmsg(c, fmi2Error, "logStatusError", "VendorEngine: fmi2SetBoolean: value reference %u cannot be set now",
             (unsigned)vr[i]);
      return fmi2Error;
    }
  for (i = 0; i < n; ++i) c->s.P.smoke_limiter = v[i] != fmi2False;
  return fmi2OK;
}

#define NO_VARIABLES_OF(T, fn)                                                                        \
  fmi2Status fn(fmi2Component comp, const fmi2ValueReference vr[], size_t n, T v[]) {               \
    Comp* c = (Comp*)comp;                                                                          \
    (void)vr; (void)v;                                                                              \
    if (!c) return fmi2Error;                                                                       \
    if (n == 0) return fmi2OK;                                                                      \
    logmsg(c, fmi2Error, "logStatusError", "VendorEngine: " #fn ": this FMU has no variables of this type"); \
    return fmi2Error;                                                                               \
  }
NO_VARIABLES_OF(fmi2Integer, fmi2GetInteger)
NO_VARIABLES_OF(fmi2String, fmi2GetString)
NO_VARIABLES_OF(const fmi2Integer, fmi2SetInteger)
NO_VARIABLES_OF(const fmi2String, fmi2SetString)

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
  Comp* c = (Comp*)comp;
  Inputs u;
  double x_before[NX], hs;
  long k, n;
  (void)noSetPrior;
  if (!c) return fmi2Error;
  if (c->s.phase != StepMode) return illegal(c, "fmi2DoStep");
  if (!(h > 0.0) || !isfinite(h)) {
    logmsg(c, fmi2Error, "logStatusError", "VendorEngine: fmi2DoStep: communication step %g is not positive", h);
    return fmi2Error;
  }
  if (fabs(t - c->s.time) > 1e-9 * (1.0 + fabs(t))) {
    logmsg(c, fmi2Error, "logStatusError", "VendorEngine: fmi2DoStep: communication point %.17g, but the FMU is at %.17g", t,
           c->s.time);
    return fmi2Error;
  }
  u = model_inputs(c, 1);
  n = (long)ceil(h / c->s.solver_step - 1e-9);
  if (n < 1) n = 1;
  hs = h / (double)n;
  memcpy(x_before, c->s.x, sizeof x_before);
  for (k = 0; k < n; ++k) {
    rk4_step(c->s.x, hs, &u, &c->s.P);
    if (!finite_state(c->s.x)) {
      memcpy(c->s.x, x_before, sizeof x_before); /* keep the last good state for the importer */
      logmsg(c, fmi2Discard, "logStatusDiscard", "VendorEngine: the solver diverged in the step from t = %g s (h = %g s)", t, h);
      return fmi2Discard;
    }
  }
  c->s.time = t + h;
  return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate* s) {
  Comp* c = (Comp*)comp;
  State* st;
  if (!c || !s) return fmi2Error;
  st = *s ? (State*)*s : (State*)c->cb->allocateMemory(1, sizeof(State));
  if (!st) return fmi2Error;
  st->magic = STATE_MAGIC;
  st->size = (unsigned)sizeof(State);
  st->s = c->s;
  *s = st;
  return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate s) {
  Comp* c = (Comp*)comp;
  const State* st = (const State*)s;
  if (!c) return fmi2Error;
  if (!st || st->magic != STATE_MAGIC || st->size != sizeof(State)) return illegal(c, "fmi2SetFMUstate (not a VendorEngine state)");
  c->s = st->s;
  return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate* s) {
  Comp* c = (Comp*)comp;
  if (!c || !s) return fmi2Error;
  if (*s) c->cb->freeMemory(*s);
  *s = NULL;
  return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate s, size_t* size) {
  (void)s;
  if (!comp || !size) return fmi2Error;
  *size = sizeof(State);
  return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
  Comp* c = (Comp*)comp;
  if (!c) return fmi2Error;
  if (!s || !bytes || size < sizeof(State)) return illegal(c, "fmi2SerializeFMUstate (buffer too small)");
  memcpy(bytes, s, sizeof(State));
  return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size, fmi2FMUstate* s) {
  Comp* c = (Comp*)comp;
  State tmp;
  if (!c) return fmi2Error;
  if (!s || !bytes || size != sizeof(State)) return illegal(c, "fmi2DeSerializeFMUstate (wrong size)");
  memcpy(&tmp, bytes, sizeof tmp);
  if (tmp.magic != STATE_MAGIC || tmp.size != sizeof(State)) return illegal(c, "fmi2DeSerializeFMUstate (not a VendorEngine state)");
  if (!*s) *s = c->cb->allocateMemory(1, sizeof(State));
  if (!*s) return fmi2Error;
  memcpy(*s, &tmp, sizeof tmp);
  return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[]) {
  (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
  return illegal((Comp*)comp, "fmi2GetDirectionalDerivative (providesDirectionalDerivative is false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
  (void)vr; (void)n; (void)order; (void)value;
  return illegal((Comp*)comp, "fmi2SetRealInputDerivatives (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
  (void)vr; (void)n; (void)order; (void)value;
  return illegal((Comp*)comp, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2CancelStep(fmi2Component comp) { return illegal((Comp*)comp, "fmi2CancelStep (steps are synchronous)"); }

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind k, fmi2Status* v) {
  (void)k; (void)v;
  return illegal((Comp*)comp, "fmi2GetStatus (no asynchronous steps)");
}
fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind k, fmi2Real* v) {
  Comp* c = (Comp*)comp;
  if (!c || !v) return fmi2Error;
  if (k != fmi2LastSuccessfulTime) return illegal(c, "fmi2GetRealStatus");
  *v = c->s.time;
  return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind k, fmi2Integer* v) {
  (void)k; (void)v;
  return illegal((Comp*)comp, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind k, fmi2Boolean* v) {
  Comp* c = (Comp*)comp;
  if (!c || !v) return fmi2Error;
  if (k != fmi2Terminated) return illegal(c, "fmi2GetBooleanStatus");
  *v = fmi2False;
  return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind k, fmi2String* v) {
  (void)k; (void)v;
  return illegal((Comp*)comp, "fmi2GetStringStatus");
}
