// dieselmpc identify (identify/command.hpp).
#include "dieselmpc/identify/command.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/identify/validation.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::identify {

GridConfig IdentifyOptions::default_grid() {
  GridConfig cfg;
  cfg.system.plant_fmu = default_plant_fmu();
  cfg.system.emissions_fmu = default_emissions_fmu();
  return cfg;
}

std::vector<double> parse_axis(const std::string& opt, const std::string& s) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(x)) throw UsageError(opt + " '" + s + "': not a number list");
    if (!v.empty() && x <= v.back()) throw UsageError(opt + " '" + s + "': values must increase");
    v.push_back(x);
  }
  if (v.empty()) throw UsageError(opt + ": empty list");
  return v;
}

std::vector<std::pair<int, int>> parse_points(const std::string& opt, const std::string& s) {
  std::vector<std::pair<int, int>> points;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    int i = -1, j = -1;
    char c = 0;
    std::stringstream is(item);
    if (!(is >> i >> c >> j) || c != ':' || i < 0 || j < 0 || !is.eof())
      throw UsageError(opt + " '" + s + "': expected i:j,i:j");
    points.emplace_back(i, j);
  }
  return points;
}

namespace {
// The output terms of format 3 (docs/identify.md, "Soot scheduled on λ, NOx on the EGR rate"): the FTP under the closed
// loop's baseline controller on the table just written (its airpath models; the baseline tuning does not use the
// emissions models), λ̂ from the table's λ_ss and the measured p_im, chi_egr and fuel command at every EMPC sample, the
// soot(λ̂) curve fitted to the NN's soot and the NOx/NOx_ss curve over the EGR rate's deviation to its NOx; then the
// table is written again, in format 3. A plant without lambda_O keeps the format-2 table, with a note.
void add_soot_lambda(GridResult& r, const GridConfig& cfg, const IdentifyOptions& o, const std::string& out) {
  if (!cfg.only.empty()) {
    r.soot_lambda_note = "none: --points identifies part of the grid (the curve's lambda needs every point's lambda_ss)";
    write_table_file(out, cfg, r);
    return;
  }
  if (!r.table.emissions_state().linear()) {
    r.soot_lambda_note = "none: a log emissions state (--log-soot/--log-nox) takes no soot lambda term";
    write_table_file(out, cfg, r);
    return;
  }
  for (const auto& p : r.points)
    if (p.ok && !(p.lambda_ss > 0)) {
      r.soot_lambda_note = "none: the plant has no lambda_O output (map it with --map lambda_O=<name>)";
      std::fprintf(stderr, "NOTE identify: %s; the table stays format 2\n", r.soot_lambda_note.c_str());
      write_table_file(out, cfg, r);
      return;
    }
  // λ_ss of every point (a failed point's from the point it was filled from, as attach_soot_lambda does).
  hierarchicalmpc::LpvTable with_lambda = r.table;
  for (const auto& p : r.points) with_lambda.point(p.op.i, p.op.j).emissions.lambda_ss = table_source(r, p).lambda_ss;
  ValidationConfig fc;
  fc.system = cfg.system;
  fc.calibration_dir = o.calibration_dir;
  fc.warmup_s = o.warmup_s;
  fc.table_file = out;
  fc.controller.fmu = o.controller;
  fc.controller.ssv = o.tuning;
  fc.ftp = true;
  fc.duration_s = 0;  // the whole cycle
  const ValidationResult f = validate_on_whtc(r.table, fc);
  std::vector<double> lambda, soot, chi_dev, nox_ratio;
  for (std::size_t k = 0; k < f.trace.t_s.size(); ++k) {
    // λ_ss interpolated like every other entry (emissions_at passes it on only with a curve, which is being fitted).
    hierarchicalmpc::EmissionsLpvModel m = with_lambda.emissions_at(f.trace.N_e[k], f.trace.w_inj[k]);
    m.lambda_ss = with_lambda.lambda_ss_at(f.trace.N_e[k], f.trace.w_inj[k]);
    lambda.push_back(hierarchicalmpc::lambda_estimate(m, Eigen::Vector3d(f.trace.p_im[k], f.trace.chi[k], f.trace.w_inj[k])));
    soot.push_back(f.trace.soot[k]);
    // The NOx EGR term: NOx / NOx_ss over the measured EGR rate's deviation from the point's (where NOx_ss > 1 ppm).
    if (m.x_ss[0] > 1) {
      chi_dev.push_back(f.trace.chi[k] - m.u_ss[1]);
      nox_ratio.push_back(f.trace.nox[k] / m.x_ss[0]);
    }
  }
  const SootLambdaFit fit = fit_soot_lambda_curve(lambda, soot, default_soot_lambda_knots());
  const SootLambdaFit nox_fit = fit_soot_lambda_curve(chi_dev, nox_ratio, default_nox_egr_knots());
  attach_soot_lambda(r, fit.curve);
  r.table.nox_egr = std::make_shared<const hierarchicalmpc::SootLambdaCurve>(nox_fit.curve);
  r.table.validate();
  std::ostringstream note;
  note << "curve fitted to the NN's soot over lambda_hat on the FTP (" << report_path(o.controller) << ", "
       << report_path(o.tuning) << ", whole cycle after a " << o.warmup_s << " s warm-up, " << fit.samples
       << " samples at the EMPC sample time), " << fit.curve.lambda.size() << " knots";
  if (!fit.dropped_knots.empty()) {
    note << " (dropped for lack of data:";
    for (double d : fit.dropped_knots) note << ' ' << d;
    note << ")";
  }
  note << ", residual RMS " << fit.rms_pct << " %; NOx EGR curve (NOx / NOx_ss over chi_egr - chi_egr_ss) on the same run, "
       << nox_fit.samples << " samples, " << nox_fit.curve.lambda.size() << " knots";
  if (!nox_fit.dropped_knots.empty()) {
    note << " (dropped:";
    for (double d : nox_fit.dropped_knots) note << ' ' << d;
    note << ")";
  }
  note << ", residual RMS " << nox_fit.rms_pct;
  r.soot_lambda_note = note.str();
  write_table_file(out, cfg, r);
  if (!o.quiet) std::fprintf(stderr, "identify: soot lambda term: %s\n", r.soot_lambda_note.c_str());
}
}  // namespace

int run(const IdentifyOptions& o) {
  GridConfig cfg = o.grid;
  cfg.command = o.command_line;
  const std::string& cal_dir = o.calibration_dir;
  // --out is a folder, like the other steps' (a table file name there is the old usage: refused, not a folder
  // named lpv_tables.txt).
  if (o.out.empty()) throw UsageError("--out: empty folder name");
  if (fs::path(o.out).extension() == ".txt" || fs::is_regular_file(o.out))
    throw UsageError("--out '" + o.out + "': expected the output folder (identify writes " + kTableFileName +
                     " and the validation plot into it), not a file");
  const std::string out = (fs::path(o.out) / kTableFileName).string();
  const std::vector<double>&speeds = o.speeds, &fuels = o.fuels;
  const bool provisional = o.provisional, quiet = o.quiet, do_validate = o.validate || o.validate_only,
             validate_only = o.validate_only, open_loop = o.open_loop;
  const std::string &trace = o.trace, &controller = o.controller, &tuning = o.tuning;
  std::string plot = o.plot;
  const double warmup = o.warmup_s;
  try {
    validate(cfg.excitation);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  int status = 0;
  if (!validate_only) {
    cfg.baseline = load_baseline(cal_dir, speeds, fuels, provisional);
    fs::create_directories(o.out);
    if (!quiet) cfg.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
    std::fprintf(stderr, "identify: %zu x %zu grid, baseline %s, %d thread(s)\n", cfg.baseline.N_e_rpm.size(),
                 cfg.baseline.w_inj_mg.size(), cfg.baseline.source.c_str(), cfg.threads);
    GridResult r = identify_grid(cfg);
    write_table_file(out, cfg, r);
    if (o.soot_lambda) add_soot_lambda(r, cfg, o, out);
    for (const auto& w : r.warnings()) std::fprintf(stderr, "%s\n", w.c_str());
    double emax = 0, amax = 0;
    for (const auto& p : r.points)
      if (p.ok) {
        emax = std::max(emax, p.emissions.spectral_radius);
        amax = std::max(amax, p.airpath.spectral_radius);
      }
    std::printf("%zu points in %.2f s wall (%d threads), %d failed; max spectral radius emissions %.4f, airpath %.4f; "
                "table %s\n",
                r.points.size(), r.wall_s, r.threads, r.failed(), emax, amax, out.c_str());
    status = r.failed() ? 1 : 0;
  }
  if (do_validate) {
    if (validate_only && !fs::is_regular_file(out))
      throw UsageError("--validate-only: no table " + out + " (identify into --out first, or pass the folder of one: "
                       "--out resources/lpv for the shipped table)");
    const hierarchicalmpc::LpvTable table = hierarchicalmpc::read_lpv_table_file(out);
    ValidationConfig vc;
    vc.system = cfg.system;
    vc.calibration_dir = cal_dir;
    vc.warmup_s = warmup;
    vc.table_file = out;
    if (!open_loop) {
      vc.controller.fmu = controller;
      vc.controller.ssv = tuning;
    }
    const ValidationResult v = validate_on_whtc(table, vc);
    if (plot.empty()) plot = (fs::path(o.out) / kValidationPlotName).string();

    const plot::Figure fig = validation_figure(v);
    if (fs::path(plot).extension() == ".svg") plot::save_svg(fig, plot);
    else plot::save_png(fig, plot);
    if (!trace.empty()) write_validation_csv(trace, v);
    std::printf("validation (%s):\n  LPV emissions, u = look-up targets: mean |error| NOx %.1f ppm, soot %.3f %%\n"
                "  LPV emissions, u = look-up targets through the EMPC's predicted airpath lag: NOx %.1f ppm, soot %.3f %%\n"
                "  LPV emissions, u = co-simulation p_im, chi_egr: NOx %.1f ppm, soot %.3f %%\n"
                "  LPV emissions, u = the airpath LPV model's p_im, chi_egr (both models from the commands): NOx %.1f ppm, soot %.3f %%\n"
                "  (co-simulation means: NOx %.1f ppm, soot %.3f %%)\n"
                "  airpath LPV: p_im %.2f kPa, chi_egr %.2f %%\n  plot %s%s%s\n",
                v.description.c_str(), v.mae_nox_trg, v.mae_soot_trg, v.mae_nox_lag, v.mae_soot_lag, v.mae_nox_act, v.mae_soot_act, v.mae_nox_air, v.mae_soot_air, v.mean_nox,
                v.mean_soot, v.mae_p_im, v.mae_chi, plot.c_str(), trace.empty() ? "" : ", traces ", trace.c_str());
  }
  return status;
}

}  // namespace dieselmpc::identify
