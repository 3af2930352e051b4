#include "dyno/dyno_main.hpp"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <unistd.h>

#include "cli/subcommands.hpp"
#include "dyno/dataset.hpp"
#include "dyno/design.hpp"
#include "dyno/envelope.hpp"
#include "dyno/procedures.hpp"
#include "dyno/sensors.hpp"
#include "dyno/test_cell.hpp"
#include "dieselmpc/datadir/datadir.hpp"

#ifndef DIESELMPC_VERSION
#define DIESELMPC_VERSION "unknown"
#endif

namespace dieselmpc::dyno {

namespace fs = std::filesystem;

namespace {
const char* kUsage = R"(usage: dieselmpc dyno [options]

The virtual test cell: the plant and emissions FMUs run through the master with the cell's instruments
(transport delays, lags, seeded noise), giving the two datasets of the paper's Sec. 2.1 (docs/dyno.md):
  steady_state.csv  idle, motoring and speed-load sites up to the full-load curve, at each the baseline
                    EGR/VGT and eight moves around it; each point ramped to, held until stable, averaged
  transient.csv     a seeded random program of tip-ins, tip-outs, speed ramps and actuator moves, 10 Hz,
                    the analysers time-aligned to the engine signals

options:
  --out DIR              output folder [resources/dyno]
  --seed N               seed of the transient program and of every sensor's noise [1]
  --points N             steady-state points [306]
  --duration S           transient duration in s; samples = 10 S + 1 [1200]
  --only steady|transient  run one dataset only
  --threads N            steady-state sites run in parallel [2]
  --system FILE.ssd      test-cell system [resources/dyno/test_cell.ssd of the source tree]
  --fmu-dir DIR          where FMUs named by the system are found when not next to it [<build>/fmus]
  --param comp.var=V     set a parameter of a component (repeatable), e.g. plant.rtol=1e-7
  --calibration DIR      baseline EGR/VGT and full-load curve tables [resources/calibration]
  --provisional-baseline use the provisional envelope of docs/dyno.md instead of calibration tables
  --ramp S               command ramp between steady-state points [3]
  --settle-min S         hold after the ramp before the stability check [15]
  --settle-max S         a point not stable by then fails [120]
  --average S            averaging window [30]
  --no-noise             instruments without noise (delays and lags kept)
  --no-align             transient readings as read, not time-aligned by the instruments' t50
  --truth                also write *_truth.csv: steady state without noise, transient before the instruments
  --quiet                no progress lines
)";

std::string joined(int argc, char** argv) {
  std::string s = "dieselmpc";
  for (int i = 0; i < argc; ++i) s += std::string(" ") + argv[i];
  return s;
}

std::string fmt(const char* f, double v) {
  char b[128];
  std::snprintf(b, sizeof b, f, v);
  return b;
}
}  // namespace

int dyno_main(int argc, char** argv) {
  cli::Args a(argc, argv, "dyno");
  fs::path out = "resources/dyno";
  fs::path system_file = datadir::resources_dir() / "dyno/test_cell.ssd";
  fs::path fmu_dir = datadir::fmu_dir();
  fs::path calib_dir = datadir::resources_dir() / "calibration";
  unsigned long long seed = 1, points = 306, threads = 2;
  double duration = 1200;
  std::string only, text;
  std::vector<std::string> params;
  bool provisional = false, truth = false, quiet = false, noise = true, align = true;
  SteadyStateSettings ss;
  while (!a.done()) {
    if (a.flag("--help") || a.flag("-h")) {
      std::cout << kUsage;
      return 0;
    }
    if (a.option("--out", text)) out = text;
    else if (a.option("--seed", seed)) {}
    else if (a.option("--points", points)) {}
    else if (a.option("--duration", duration)) {}
    else if (a.option("--threads", threads)) {}
    else if (a.option("--only", only)) {
      if (only != "steady" && only != "transient") throw cli::UsageError("--only " + only + ": use steady or transient");
    } else if (a.option("--system", text)) system_file = text;
    else if (a.option("--fmu-dir", text)) fmu_dir = text;
    else if (a.option("--param", text)) params.push_back(text);
    else if (a.option("--calibration", text)) calib_dir = text;
    else if (a.flag("--provisional-baseline")) provisional = true;
    else if (a.option("--ramp", ss.ramp_s)) {}
    else if (a.option("--settle-min", ss.settle_min_s)) {}
    else if (a.option("--settle-max", ss.settle_max_s)) {}
    else if (a.option("--average", ss.average_s)) {}
    else if (a.flag("--no-noise")) noise = false;
    else if (a.flag("--no-align")) align = false;
    else if (a.flag("--truth")) truth = true;
    else if (a.flag("--quiet")) quiet = true;
    else a.unknown();
  }
  if (points == 0) throw cli::UsageError("--points must be at least 1");
  if (!(duration >= 0.1)) throw cli::UsageError("--duration must be at least 0.1 s");
  if (threads == 0) throw cli::UsageError("--threads must be at least 1");
  if (ss.settle_max_s < ss.settle_min_s) throw cli::UsageError("--settle-max must not be below --settle-min");
  if (!(ss.average_s > 0)) throw cli::UsageError("--average must be positive");
  ss.threads = static_cast<unsigned>(threads);

  // The calibration tables when this build can read them and they exist (or were asked for); else the
  // provisional envelope, said so on stderr and in the headers.
  Envelope env;
  const bool calib_given = [&] {
    for (int i = 1; i < argc; ++i)
      if (std::string(argv[i]).rfind("--calibration", 0) == 0) return true;
    return false;
  }();
  std::error_code ec0;
  if (provisional) env = provisional_envelope();
  else if (calib_given || (have_calibration_library() && fs::exists(calib_dir / "baseline_calibration.csv", ec0)))
    env = calibration_envelope(calib_dir);
  else {
    env = provisional_envelope();
    if (!quiet)
      std::cerr << "dyno: no calibration tables (" << (have_calibration_library() ? calib_dir.string() : "no calibration library in this build")
                << "): using the provisional envelope of docs/dyno.md\n";
  }
  CellConfig cc;
  cc.system_file = system_file;
  cc.fmu_dir = fmu_dir;
  cc.params = params;
  const TestCell cell(cc);
  SensorSettings sensors;
  sensors.noise = noise;
  fs::create_directories(out);

  const std::string command = joined(argc, argv);
  auto header = [&](const std::string& what) {
    FileHeader h;
    h.lines = {"dieselmpc dyno: virtual test cell, " + what,
               "command: " + command,
               "version: dieselmpc " DIESELMPC_VERSION,
               "seed: " + std::to_string(seed),
               "system: " + fs::proximate(system_file).lexically_normal().string() + ": " + cell.describe(),
               "envelope: " + env.source};
    for (const auto& p : params) h.lines.push_back("parameter: " + p);
    return h;
  };
  const bool tty = isatty(fileno(stderr));
  auto say = [&](const std::string& s) {
    if (!quiet) std::cerr << s << "\n";
  };
  int status = 0;

  if (only != "transient") {
    SteadyDesignOptions dopt;
    dopt.points = points;
    const auto design = steady_state_design(env, dopt);
    FileHeader h = header("steady-state dataset, " + std::to_string(design.size()) + " points");
    h.lines.push_back("design: " + std::to_string(design.back().site) + " speed-load sites (" +
                      (dopt.idle_site ? "idle at " + fmt("%.0f", env.N_e_min_rpm) + " rpm and zero torque, then " : std::string()) +
                      "Halton bases 2/3 over N_e " + fmt("%.0f", env.N_e_min_rpm) + "-" + fmt("%.0f", env.N_e_max_rpm) +
                      " rpm x load: " + fmt("%.0f", 100 * dopt.motoring_share) + " % of the axis at motoring (" +
                      fmt("%g", env.w_inj_overrun_mg) + " mg), " + fmt("%.0f", 100 * dopt.low_load_share) +
                      " % over the overrun band up to 5 % of full-load torque, the rest up to full load), at each the "
                      "baseline EGR/VGT and the moves "
                      "EGR+-" + fmt("%.0f", dopt.egr_step_pct) + " x VGT+-" + fmt("%.0f", dopt.vgt_step_pct) +
                      " %-points (3x3; a move past the travel goes 2 steps the other way)");
    h.lines.push_back("procedure: ramp " + fmt("%g", ss.ramp_s) + " s, hold >= " + fmt("%g", ss.settle_min_s) +
                      " s until stable (drift over " + fmt("%g", ss.stability_window_s) + " s <= " +
                      fmt("%g", 100 * ss.stability_rel) + " % + floor on p_im, p_em, maf, M_e, NOx, soot; max " +
                      fmt("%g", ss.settle_max_s) + " s), then average " + fmt("%g", ss.average_s) + " s at " +
                      fmt("%g", ss.sample_hz) + " Hz; communication step " + fmt("%g", cc.step_s) + " s");
    for (const auto& l : describe_sensors(sensors)) h.lines.push_back(l);
    h.lines.push_back("columns: point, Table 1 candidates (means), NOx [ppm], soot [%, opacity], extras; NOx_sd/soot_sd: "
                      "sd of the samples; t_settle: hold until stable; stability: drift/allowed at the start of averaging; "
                      "site, move (0 baseline, 1 EGR+, 2 EGR-, 3 VGT+, 4 VGT-, 5 EGR+VGT+, 6 EGR+VGT-, 7 EGR-VGT+, 8 EGR-VGT-)");
    say("dyno: steady state, " + std::to_string(design.size()) + " points on " + std::to_string(ss.threads) + " thread(s)");
    auto progress = [&](const std::string& s) {
      if (quiet) return;
      if (tty || s.find("FAILED") != std::string::npos) std::cerr << s << "\n";
    };
    const SteadyOutcome res = run_steady_state(cell, design, sensors, ss, seed, progress);
    // No wall time in the file: the same command and build give the same bytes (a test re-runs parts of it).
    h.lines.push_back("failed points: " + std::to_string(res.failures.size()));
    write_steady_state(out / "steady_state.csv", res, sensors, h, false);
    if (truth) write_steady_state(out / "steady_state_truth.csv", res, sensors, h, true);
    const fs::path failures = out / "steady_state_failures.txt";
    std::error_code ec;
    fs::remove(failures, ec);
    if (!res.failures.empty()) {
      write_failures(failures, res, h);
      for (const auto& f : res.failures) std::cerr << "dyno: steady state: " << f.message << "\n";
      std::cerr << "dyno: " << res.failures.size() << " of " << design.size() << " steady-state points failed (listed in "
                << failures.string() << "); " << (out / "steady_state.csv").string() << " holds the "
                << res.results.size() << " others\n";
      status = 1;
    }
    say("dyno: " + (out / "steady_state.csv").string() + ": " + std::to_string(res.results.size()) + " points, " +
        fmt("%.1f", res.wall_s) + " s wall");
  }

  if (only != "steady") {
    TransientOptions topt;
    topt.duration_s = duration;
    topt.seed = seed;
    const TransientProgram program(env, topt);
    FileHeader h = header("transient dataset, " + fmt("%g", duration) + " s at 10 Hz");
    h.lines.push_back("program: seeded random sequence (seed above) of " + std::to_string(program.events().size()) +
                      " events: tip-ins (+25..80 % load in 0.1-1 s), tip-outs (-25..80 % or to overrun), speed ramps "
                      "(50-300 rpm/s), actuator moves (EGR +-" + fmt("%g", topt.egr_offset_max_pct) + ", VGT +-" +
                      fmt("%g", topt.vgt_offset_max_pct) + " %-points around the baseline, or with probability " +
                      fmt("%g", topt.wide_move_share) + " to a position anywhere in EGR " + fmt("%g", env.u_egr_min_pct) +
                      "-" + fmt("%g", env.u_egr_max_pct) + " %, VGT " + fmt("%g", env.u_vgt_min_pct) + "-" +
                      fmt("%g", env.u_vgt_max_pct) + " %); holds 2-12 s");
    TransientSettings tset;
    tset.time_align = align;
    h.lines.push_back("procedure: commands at every " + fmt("%g", cc.step_s) + " s communication step, channels sampled at " +
                      fmt("%g", tset.sample_hz) + " Hz");
    for (const auto& l : describe_sensors(sensors)) h.lines.push_back(l);
    h.lines.push_back(align ? describe_alignment(sensors, tset.sample_hz) : "alignment: none (--no-align): readings as read");
    const auto t0 = std::chrono::steady_clock::now();
    TransientWriter w(out / "transient.csv", sensors, h, false);
    std::unique_ptr<TransientWriter> wt;
    if (truth) {
      FileHeader ht = h;
      ht.lines[0] += " (truth: the signals before the instruments)";
      ht.lines.back() = "alignment: none needed (no instruments, no delays)";
      wt = std::make_unique<TransientWriter>(out / "transient_truth.csv", sensors, ht, true);
    }
    say("dyno: transient, " + fmt("%g", duration) + " s, " + std::to_string(program.events().size()) + " events");
    double next_report = 0;
    try {
      run_transient(cell, program, sensors, tset, seed, [&](const TransientSample& x) {
        w.write(x);
        if (wt) wt->write(x);
        if (!quiet && tty && x.t_s >= next_report) {
          std::cerr << "transient " << fmt("%.0f", x.t_s) << " / " << fmt("%g", duration) << " s\r" << std::flush;
          next_report += 30;
        }
      });
    } catch (const std::exception& e) {
      std::cerr << "dyno: " << e.what() << "\ndyno: " << (out / "transient.csv").string() << " keeps the " << w.rows()
                << " samples before the failure\n";
      return 1;
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    say("dyno: " + (out / "transient.csv").string() + ": " + std::to_string(w.rows()) + " samples, " +
        fmt("%.1f", wall) + " s wall");
  }
  return status;
}

}  // namespace dieselmpc::dyno

namespace dieselmpc::cli {
int dyno_main(int argc, char** argv) { return dieselmpc::dyno::dyno_main(argc, argv); }
}  // namespace dieselmpc::cli
