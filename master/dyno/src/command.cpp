#include "dieselmpc/dyno/command.hpp"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <utility>
#include <vector>
#include <unistd.h>

#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/dyno/dataset.hpp"
#include "dieselmpc/dyno/design.hpp"
#include "dieselmpc/dyno/envelope.hpp"
#include "dieselmpc/dyno/procedures.hpp"
#include "dieselmpc/dyno/sensors.hpp"
#include "dieselmpc/dyno/test_cell.hpp"
#include "dieselmpc/datadir/datadir.hpp"

#ifndef DIESELMPC_VERSION
#define DIESELMPC_VERSION "unknown"
#endif

namespace dieselmpc::dyno {

namespace fs = std::filesystem;

namespace {

std::string fmt(const char* f, double v) {
  char b[128];
  std::snprintf(b, sizeof b, f, v);
  return b;
}
}  // namespace

std::filesystem::path default_system_file() { return datadir::resources_dir() / "dyno/test_cell.ssd"; }
std::filesystem::path default_fmu_dir() { return datadir::fmu_dir(); }
std::filesystem::path default_calibration_dir() { return datadir::resources_dir() / "calibration"; }
std::filesystem::path default_closed_loop_system_file() { return datadir::resources_dir() / "dyno/test_cell_closed_loop.ssd"; }
std::filesystem::path default_tuning_dir() { return datadir::resources_dir() / "hierarchicalmpc"; }

int run(const DynoOptions& o) {
  const fs::path &out = o.out, &system_file = o.system_file, &fmu_dir = o.fmu_dir, &calib_dir = o.calibration_dir;
  const unsigned long long seed = o.seed, points = o.points, threads = o.threads;
  const double duration = o.duration_s;
  const std::string& only = o.only;
  const std::vector<std::string>& params = o.params;
  const bool provisional = o.provisional_baseline, truth = o.truth, quiet = o.quiet, noise = o.noise, align = o.align;
  SteadyStateSettings ss = o.steady;
  if (!only.empty() && only != "steady" && only != "transient") throw UsageError("--only " + only + ": use steady or transient");
  if (points == 0) throw UsageError("--points must be at least 1");
  if (!(duration >= 0.1)) throw UsageError("--duration must be at least 0.1 s");
  if (threads == 0) throw UsageError("--threads must be at least 1");
  if (!(o.closed_loop_s >= 0)) throw UsageError("--closed-loop must be 0 (none) or a duration in s");
  if (!(o.closed_loop_idle_share >= 0 && o.closed_loop_idle_share <= 1))
    throw UsageError("--closed-loop-idle must be a share in [0, 1]");
  if (!(o.closed_loop_speed_min_rpm >= 0 && o.closed_loop_speed_max_rpm >= 0))
    throw UsageError("--closed-loop-speeds: the speeds must be positive (rpm)");
  if (!(o.coupled_step_share >= 0 && o.coupled_step_share <= 1))
    throw UsageError("--coupled-steps must be a share in [0, 1]");
  if (ss.settle_max_s < ss.settle_min_s) throw UsageError("--settle-max must not be below --settle-min");
  if (!(ss.average_s > 0)) throw UsageError("--average must be positive");
  ss.threads = static_cast<unsigned>(threads);

  // The calibration tables when this build can read them and they exist (or were asked for); else the
  // provisional envelope, said so on stderr and in the headers.
  Envelope env;
  const bool calib_given = o.calibration_given;
  std::error_code ec0;
  if (provisional) env = provisional_envelope();
  else if (calib_given || fs::exists(calib_dir / "baseline_calibration.csv", ec0))
    env = calibration_envelope(calib_dir);
  else {
    env = provisional_envelope();
    if (!quiet)
      std::cerr << "dyno: no calibration tables (" << calib_dir.string()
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

  const std::string& command = o.command_line;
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
                      (dopt.idle_site ? "idle at " + fmt("%.0f", env.N_e_min_rpm) + " rpm and zero torque, " : std::string()) +
                      (dopt.low_speed_sites ? "idle at " + fmt("%.0f", env.N_e_idle_rpm) + " rpm, motoring and full load at " +
                                                  fmt("%.0f", env.N_e_min_rpm) + " rpm, " : std::string()) + "then " +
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
    topt.coupled_step_share = o.coupled_step_share;
    const TransientProgram program(env, topt);
    // The closed-loop segments: one drive program per tuning, each with its own seeds, the controller in the loop.
    std::vector<ClosedLoopSegment> segments;
    std::unique_ptr<TestCell> cl_cell;
    if (o.closed_loop_s > 0) {
      segments = closed_loop_segments(o.tuning_dir, seed, duration, o.closed_loop_s);
      for (auto& sg : segments) {
        sg.options.speed_min_rpm = o.closed_loop_speed_min_rpm;
        sg.options.speed_max_rpm = o.closed_loop_speed_max_rpm;
        sg.options.idle_share = o.closed_loop_idle_share;
        try {
          (void)TransientProgram(env, sg.options);
        } catch (const std::invalid_argument& e) {
          throw UsageError(std::string("--closed-loop-speeds: ") + e.what());
        }
      }
      CellConfig ccl = cc;
      ccl.system_file = o.closed_loop_system_file;
      cl_cell = std::make_unique<TestCell>(ccl);
      if (cl_cell->actuator_commands())
        throw UsageError("--closed-loop-system " + o.closed_loop_system_file.string() +
                         ": the system takes EGR/VGT commands (u_egr, u_vgt inputs); the closed-loop cell's controller sets them");
    }
    const double total_s = duration + static_cast<double>(segments.size()) * (o.closed_loop_s + 0.1);
    FileHeader h = header("transient dataset, " + fmt("%g", duration) + " s at 10 Hz" +
                          (segments.empty() ? std::string()
                                            : " and " + std::to_string(segments.size()) + " closed-loop segments of " +
                                                  fmt("%g", o.closed_loop_s) + " s"));
    h.lines.push_back("program: seeded random sequence (seed above) of " + std::to_string(program.events().size()) +
                      " events: tip-ins (+25..80 % of the room to full load or to full load, in 0.1-1 s), tip-outs "
                      "(-25..80 % or to overrun), speed ramps (50-300 rpm/s, N_e " + fmt("%.0f", env.N_e_min_rpm) + "-" +
                      fmt("%.0f", env.N_e_max_rpm) + " rpm), idle (down to " + fmt("%.0f", env.N_e_min_rpm) + "-" +
                      fmt("%.0f", env.N_e_idle_rpm) + " rpm at zero torque, actuators moved), actuator moves (EGR +-" +
                      fmt("%g", topt.egr_offset_max_pct) + ", VGT +-" + fmt("%g", topt.vgt_offset_max_pct) +
                      " %-points around the baseline, with probability " + fmt("%g", topt.end_stop_share) +
                      " stepped to an end stop, else with probability " + fmt("%g", topt.wide_move_share) +
                      " to a position anywhere in EGR " + fmt("%g", env.u_egr_min_pct) + "-" + fmt("%g", env.u_egr_max_pct) +
                      " %, VGT " + fmt("%g", env.u_vgt_min_pct) + "-" + fmt("%g", env.u_vgt_max_pct) + " %); " +
                      fmt("%g", topt.coupled_step_share) +
                      " of the tip-ins and tip-outs with both actuators stepped with the fuel towards the side an airpath "
                      "controller takes (tip-in: EGR and VGT closing; tip-out: EGR opening, VGT closing; each to the end "
                      "stop, the 30 % of the travel next to it or anywhere, with chances 1/2, 1/4, 1/4); holds 2-12 s");
    if (!segments.empty()) {
      // The drive program's departures from the default (none: the header as before these options).
      std::string drive;
      const TransientOptions& d = segments.front().options;
      if (o.closed_loop_speed_min_rpm > 0 || o.closed_loop_speed_max_rpm > 0)
        drive += "; start and speed ramps in " +
                 fmt("%.0f", d.speed_min_rpm > 0 ? std::max(d.speed_min_rpm, env.N_e_min_rpm) : env.N_e_min_rpm) + "-" +
                 fmt("%.0f", d.speed_max_rpm > 0 ? std::min(d.speed_max_rpm, env.N_e_max_rpm) : env.N_e_max_rpm) + " rpm";
      if (d.idle_share != TransientOptions{}.idle_share) drive += "; idle share " + fmt("%g", d.idle_share);
      std::string l = "closed loop: from t = " + fmt("%g", duration + 0.1) + " s, " + std::to_string(segments.size()) +
                      " segments of " + fmt("%g", o.closed_loop_s) + " s in " +
                      fs::proximate(o.closed_loop_system_file).lexically_normal().string() + " (" + cl_cell->describe() +
                      "), the controller mpc setting u_egr, u_vgt and w_inj from the dyno's speed and fuel demand, with "
                      "the tunings";
      for (const auto& sg : segments) l += " " + sg.tuning;
      l += " (" + fs::proximate(o.tuning_dir).lexically_normal().string() +
           ") in turn; each a drive program of tip-ins, tip-outs, speed ramps and idle (as above, no actuator moves; "
           "seeds derived from the seed above" + drive +
           "), started at its first command's steady state";
      h.lines.push_back(l);
    }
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
      auto sink = [&](const TransientSample& x) {
        w.write(x);
        if (wt) wt->write(x);
        if (!quiet && tty && x.t_s >= next_report) {
          std::cerr << "transient " << fmt("%.0f", x.t_s) << " / " << fmt("%g", total_s) << " s\r" << std::flush;
          next_report += 30;
        }
      };
      run_transient(cell, program, sensors, tset, seed, sink);
      for (const auto& sg : segments) {
        const TransientProgram drive(env, sg.options);
        TransientSettings cs = tset;
        cs.time_offset_s = sg.start_s;
        cs.parameters = sg.parameters;
        say("dyno: closed loop, tuning " + sg.tuning + ", " + fmt("%g", o.closed_loop_s) + " s from t = " +
            fmt("%g", sg.start_s) + " s, " + std::to_string(drive.events().size()) + " events");
        run_transient(*cl_cell, drive, sensors, cs, sg.noise_seed, sink);
      }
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
