#include "dieselmpc/retarget/retarget.hpp"

#include "file_edit.hpp"
#include "dieselmpc/retarget/tunings.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/calibrate/command.hpp"
#include "dieselmpc/common/cpu_time.hpp"
#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/cycles/from_calibration.hpp"
#include "dieselmpc/cycles/scenario.hpp"
#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/datadir/datadir.hpp"
#include "dieselmpc/lpv/lpv_file.hpp"
#include "dieselmpc/dyno/command.hpp"
#include "dieselmpc/identify/command.hpp"
#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/train/command.hpp"

namespace dieselmpc::retarget {
namespace fs = std::filesystem;

namespace {

using detail::num;
using detail::read_text;
using detail::replace_once;
using detail::StepError;
using detail::write_text;

// The project's closed loop with the plant swapped; the physics second opinion removed when `physics` is false.
std::string closed_loop_ssd(const fs::path& shipped, const std::string& plant_source, bool physics,
                            const std::string& nn_binding, const std::string& physics_note) {
  std::string s = read_text(shipped);
  replace_once(s, "<ssd:Component name=\"plant\" source=\"DieselAirpath.fmu\"", "<ssd:Component name=\"plant\" source=\"" + plant_source + "\"", shipped);
  replace_once(s, "<ssd:ParameterBinding source=\"../hierarchicalmpc/baseline.ssv\"/>", "<ssd:ParameterBinding source=\"tunings/baseline.ssv\"/>", shipped);
  if (!nn_binding.empty())
    replace_once(s, "<ssd:Component name=\"nn\" source=\"EmissionsNN.fmu\" type=\"application/x-fmu-sharedlibrary\"/>",
                 "<ssd:Component name=\"nn\" source=\"EmissionsNN.fmu\" type=\"application/x-fmu-sharedlibrary\">\n"
                 "        <ssd:ParameterBindings>\n          <ssd:ParameterBinding source=\"" + nn_binding +
                     "\"/>\n        </ssd:ParameterBindings>\n      </ssd:Component>",
                 shipped);
  if (!physics) {
    replace_once(s, "      <ssd:Component name=\"physics\" source=\"EmissionsPhysics.fmu\" type=\"application/x-fmu-sharedlibrary\"/>\n", "", shipped);
    // Every connection into the physics component, and its comment.
    std::string out;
    std::istringstream in(s);
    for (std::string line; std::getline(in, line);) {
      if (line.find("endElement=\"physics\"") != std::string::npos) continue;
      if (line.find("<!-- second opinion: the physics model") != std::string::npos) {
        out += "      <!-- " + physics_note + " -->\n";
        continue;
      }
      out += line + "\n";
    }
    s = out;
  }
  replace_once(s, "<ssd:SystemStructureDescription", "<!-- Made by `dieselmpc retarget` (DIR/retarget.md): the project's closed loop with the plant "
                                                     "swapped; every file it names is inside this folder. -->\n<ssd:SystemStructureDescription", shipped);
  return s;
}

// The test cell with the plant swapped (sources relative to DIR/systems/).
std::string test_cell_ssd(const fs::path& shipped, const std::string& plant_source) {
  std::string s = read_text(shipped);
  replace_once(s, "<ssd:Component name=\"plant\" source=\"DieselAirpath.fmu\"", "<ssd:Component name=\"plant\" source=\"" + plant_source + "\"", shipped);
  return s;
}

}  // namespace

std::string retarget_step_ramp(const fs::path& shipped_case, const fs::path& shipped_cal, const fs::path& new_cal) {
  const auto fl0 = calibrate::FullLoadCurve::load(shipped_cal / calibrate::kFullLoadFile);
  const auto fl1 = calibrate::FullLoadCurve::load(new_cal / calibrate::kFullLoadFile);
  const cycles::StepRampCase sr = cycles::load_step_ramp(shipped_case, fl0.N_e_min_rpm(), fl0.N_e_max_rpm());
  std::ostringstream out;
  out << "# The paper's Sec. 4.1 case (cycles/step_ramp.csv) at the same relative operating point on this plant, made by\n"
         "# `dieselmpc retarget`: each speed at the same fraction of the speed range ("
      << num(fl0.N_e_min_rpm()) << ".." << num(fl0.N_e_max_rpm()) << " -> " << num(fl1.N_e_min_rpm()) << ".."
      << num(fl1.N_e_max_rpm())
      << " rpm), each fuel at the same fraction of the full-load fuel at its speed (" << shipped_cal.string() << " -> this calibration).\n"
         "# Time 0 is the end of the 30 s warm-up, which holds the first row; a time written twice is a step.\n"
         "time_s,N_e,w_inj_trg\ns,rpm,mg/stroke\n";
  for (std::size_t k = 0; k < sr.t_s.size(); ++k) {
    const double r_speed = (sr.N_e_rpm[k] - fl0.N_e_min_rpm()) / (fl0.N_e_max_rpm() - fl0.N_e_min_rpm());
    const double n1 = std::round(fl1.N_e_min_rpm() + r_speed * (fl1.N_e_max_rpm() - fl1.N_e_min_rpm()));
    const double r_load = sr.w_inj_mg[k] / fl0.fuel_max_mg(sr.N_e_rpm[k]);
    const double w1 = std::round(r_load * fl1.fuel_max_mg(n1) * 10.0) / 10.0;
    out << csv::format_number(sr.t_s[k]) << "," << csv::format_number(n1) << "," << csv::format_number(w1) << "\n";
  }
  return out.str();
}

double soot_level_ratio(const fs::path& new_lpv, const fs::path& shipped_lpv) {
  const auto t1 = hierarchicalmpc::read_lpv_table_file(new_lpv.string());
  const auto t0 = hierarchicalmpc::read_lpv_table_file(shipped_lpv.string());
  // Each new grid point against the shipped table at the same relative position (fraction of the speed
  // range, fraction of the largest grid fuel), so that two grids of different size compare like for like.
  const auto &n1 = t1.speeds_rpm(), &w1 = t1.fuels_mg(), &n0 = t0.speeds_rpm(), &w0 = t0.fuels_mg();
  auto rel = [](double x, const std::vector<double>& axis) {
    return axis.size() > 1 ? (x - axis.front()) / (axis.back() - axis.front()) : 0.0;
  };
  double s1 = 0, s0 = 0;
  for (int i = 0; i < t1.num_speeds(); ++i)
    for (int j = 0; j < t1.num_fuels(); ++j) {
      const auto& e1 = t1.point(i, j).emissions;  // x_ss in the state's coordinates (log soot in format 2)
      s1 += e1.state.to_physical(1, e1.x_ss(1));
      const double n = n0.front() + rel(n1[i], n1) * (n0.back() - n0.front());
      const double w = w1[j] / w1.back() * w0.back();
      const auto e0 = t0.emissions_at(n, w);
      s0 += e0.state.to_physical(1, e0.x_ss(1));
    }
  if (!(s1 > 0) || !(s0 > 0)) throw StepError(new_lpv.string() + ": no positive steady soot on the grid");
  return s1 / s0;
}

int run(const RetargetOptions& o) {
  if (o.plant_fmu.empty()) throw UsageError("--plant FMU is required");
  if (o.out_dir.empty()) throw UsageError("--out DIR is required");
  if (!fs::is_regular_file(o.plant_fmu)) throw UsageError("--plant " + o.plant_fmu.string() + ": no such file");
  const fs::path dir = fs::absolute(o.out_dir).lexically_normal();
  const fs::path res = datadir::resources_dir();
  if (fs::exists(res)) {
    const fs::path tree = fs::canonical(res).parent_path();  // the data folder's resources/ links into the checkout
    const fs::path rel = fs::weakly_canonical(dir).lexically_relative(tree);
    if (rel == "." || (!rel.empty() && *rel.begin() == "resources") || (!rel.empty() && *rel.begin() == "cycles"))
      throw UsageError("--out " + o.out_dir.string() + " is the source tree (" + tree.string() +
                       ") or its data; retarget writes into a folder of its own");
  }
  const fs::path fmus = o.fmu_dir.empty() ? datadir::fmu_dir() : fs::absolute(o.fmu_dir);
  auto say = [&](const std::string& line) {
    if (!o.quiet) std::cout << "retarget: " << line << "\n" << std::flush;
  };
  std::vector<std::string> record;  // the lines of retarget.md's "what was done"
  const auto wall0 = std::chrono::steady_clock::now();
  const double cpu0 = process_cpu_seconds(), load_start = load_average_1min();
  std::string step = "setup";
  auto timed = [&](const std::string& name, auto&& f) {
    step = name;
    say(name + " ...");
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = process_cpu_seconds(), load0 = load_average_1min();
    f();
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // The load average at both ends says how shared the machine was (wall time counts the others' time as ours).
    record.push_back("- " + name + ": " + num(wall, "%.1f") + " s wall, " + num(process_cpu_seconds() - c0, "%.1f") +
                     " s CPU (user + system, all threads), load average " + num(load0, "%.1f") + " -> " +
                     num(load_average_1min(), "%.1f"));
    say(name + " done (" + num(wall, "%.1f") + " s wall)");
  };
  auto check = [&](int status, const std::string& what) {
    if (status != 0) throw StepError(what + " failed (exit status " + std::to_string(status) + "; its message is above)");
  };
  try {
    fs::create_directories(dir);
    // 1. The plant, inside DIR (sources are relative to the files that name them).
    const std::string plant_name = o.plant_fmu.filename().string();
    const fs::path plant = dir / "plant" / plant_name;
    fs::create_directories(plant.parent_path());
    if (!fs::exists(plant) || !fs::equivalent(plant, o.plant_fmu)) fs::copy_file(o.plant_fmu, plant, fs::copy_options::overwrite_existing);
    const auto plant_fmu = master::Fmu::load(plant);
    const auto ours = master::Fmu::load(fmus / "DieselAirpath.fmu");
    const bool same_engine = plant_fmu->model_description().guid == ours->model_description().guid;
    std::vector<std::string> plant_params;
    for (const auto& [k, v] : o.plant_parameters) plant_params.push_back("plant." + k + "=" + v);

    // 2. Calibration through FMI.
    timed("calibrate", [&] {
      calibrate::CalibrateOptions c;
      c.plant_fmu = plant.string();
      c.plant_parameters = o.plant_parameters;
      c.out_dir = (dir / "calibration").string();
      c.threads = o.threads;
      c.quiet = true;
      c.command_line = o.command_line + " (calibrate --plant " + plant_name + ")";
      if (!std::isnan(o.lambda_min)) c.full_load.lambda_min = o.lambda_min;
      if (!std::isnan(o.p_em_max_kPa)) c.full_load.p_em_max_kPa = o.p_em_max_kPa;
      if (!std::isnan(o.n_t_max_rpm)) c.full_load.n_t_max_rpm = o.n_t_max_rpm;
      if (o.coarse) {
        // 11 curve speeds, a 5 x 4 grid (plus idle and two light-load fuels, below), over the plant's declared ranges (calibrate::adapt_to_plant's rules).
        calibrate::FmiPlant probe(plant_fmu, [&] { calibrate::FmiPlantOptions po; po.parameters = o.plant_parameters; return po; }());
        const double n0 = probe.speed_range().min, n1 = probe.speed_range().max, w0 = probe.fuel_range().min, w1 = probe.fuel_range().max;
        c.curve_speeds_rpm.clear(), c.baseline.speeds_rpm.clear();
        for (int k = 0; k <= 10; ++k) c.curve_speeds_rpm.push_back(std::round(n0 + (n1 - n0) * k / 10.0));
        for (int k = 0; k <= 4; ++k) c.baseline.speeds_rpm.push_back(std::round(n0 + (n1 - n0) * k / 4.0));
        // And the cycles' idle speed, where the WHTC spends a fifth of its time: interpolated between 500 and
        // 1000 rpm and 1.5 and 50 mg, the idle models and targets made EMPC-B's EGR command chatter there on the
        // vendor plant (12 % of the idle time; 3 % with the idle point in the grid: docs/vendor_plant.md).
        if (cycles::kDefaultIdle_rpm > n0 && cycles::kDefaultIdle_rpm < n1 &&
            std::find(c.baseline.speeds_rpm.begin(), c.baseline.speeds_rpm.end(), cycles::kDefaultIdle_rpm) == c.baseline.speeds_rpm.end()) {
          c.baseline.speeds_rpm.push_back(cycles::kDefaultIdle_rpm);
          std::sort(c.baseline.speeds_rpm.begin(), c.baseline.speeds_rpm.end());
        }
        // w1 / 30 (5 mg of the vendor plant's 150): the light load of idle (3.7 mg there) and of the cycles'
        // motoring-near phases, between the smallest fuel and a third of the range. w1 / 10 (15 mg): the urban
        // part's light load (the WHTC's first 300 s run at 5-30 mg), where models interpolated across 5-50 mg made
        // EMPC-B raise NOx on the vendor plant with session 9's network (docs/vendor_plant.md).
        // The light loads above the smallest fuel only (a plant whose range starts above w1 / 10 keeps fewer).
        c.baseline.fuels_mg = {w0};
        for (const double w : {w1 / 30.0, w1 / 10.0, w1 / 3.0, 2.0 * w1 / 3.0, w1})
          if (w > c.baseline.fuels_mg.back()) c.baseline.fuels_mg.push_back(w);
        c.given.curve_speeds = c.given.grid_speeds = c.given.grid_fuels = true;
      }
      check(calibrate::run(c), "calibrate");
    });

    // 3. Dyno + training, or the shipped NN.
    std::string nn_binding;
    std::size_t epochs_trained = 0;
    if (!o.keep_nn) {
      timed("dyno", [&] {
        write_text(dir / "systems" / "test_cell.ssd", test_cell_ssd(res / "dyno" / "test_cell.ssd", "../plant/" + plant_name));
        dyno::DynoOptions d;
        d.out = dir / "dyno";
        d.system_file = dir / "systems" / "test_cell.ssd";
        d.fmu_dir = fmus;
        d.calibration_dir = dir / "calibration";
        d.calibration_given = true;
        d.params = plant_params;
        d.threads = o.threads;
        d.truth = true;
        d.quiet = o.quiet;
        d.command_line = o.command_line + " (dyno)";
        if (o.coarse) d.points = 60, d.duration_s = 300;
        check(dyno::run(d), "dyno");
      });
      timed("train", [&] {
        train::TrainCommandOptions t;
        t.config.steady_csv = dir / "dyno" / "steady_state.csv";
        t.config.transient_csv = dir / "dyno" / "transient.csv";
        t.config.out_dir = dir / "nn";
        // The EmissionsNN FMU's ten inputs (paper Table 1 less the pilot), whatever the selection rule would keep.
        t.config.forced_inputs = {signals::p_rail, signals::soi_main, signals::q_main, signals::M_e, signals::N_e,
                                  signals::p_im,   signals::p_em,     signals::maf,    signals::u_egr, signals::u_vgt};
        if (o.epochs > 0) t.config.opts.epochs = o.epochs;  // else train's own default (and its optimiser's schedule)
        epochs_trained = t.config.opts.epochs;
        t.config.verbose = !o.quiet;
        t.config.command_line = o.command_line + " (train)";
        check(train::run(t), "train");
      });
      write_text(dir / "nn" / "nn.ssv",
                 "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- The NN retrained on this plant's test-cell data (retarget.md). -->\n"
                 "<ssv:ParameterSet version=\"1.0\" name=\"nn\" xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\">\n"
                 "  <ssv:Parameters>\n    <ssv:Parameter name=\"weights\"><ssv:String value=\"file:emissions_nn.weights\"/></ssv:Parameter>\n"
                 "  </ssv:Parameters>\n</ssv:ParameterSet>\n");
      nn_binding = "nn/nn.ssv";
    }

    // 4. Identification on the plant and the loop's NN.
    timed("identify", [&] {
      identify::IdentifyOptions id;
      id.grid.system.plant_fmu = plant;
      id.grid.system.emissions_fmu = fmus / "EmissionsNN.fmu";
      id.grid.system.params = plant_params;
      if (!o.keep_nn) id.grid.system.params.push_back("emissions.weights=" + (dir / "nn" / "emissions_nn.weights").string());
      id.grid.threads = static_cast<int>(o.threads);
      id.calibration_dir = (dir / "calibration").string();
      id.out = (dir / "lpv").string();  // identify writes <out>/lpv_tables.txt
      id.quiet = true;
      id.command_line = o.command_line + " (identify)";
      if (o.coarse) id.grid.excitation.record_s = 30.0;
      fs::create_directories(dir / "lpv");
      check(identify::run(id), "identify");
    });

    // 5. Tunings: the shipped five on DIR's LPV table and targets; the soot limit relative to the steady soot level;
    // the inner airpath MPC's weights by the rule on DIR's table (tunings.hpp).
    AirpathChoice airpath;
    timed("airpath weights", [&] { airpath = choose_airpath(dir / "lpv" / "lpv_tables.txt"); });
    const std::string airpath_summary = airpath.summary();
    say(airpath_summary);
    const double soot_ratio = soot_level_ratio(dir / "lpv" / "lpv_tables.txt", res / "lpv" / "lpv_tables.txt");
    const std::string rule =
        "Made by `dieselmpc retarget` from resources/hierarchicalmpc/ (retarget.md): lpv_file and targets_file are this folder's "
        "(file: paths relative to this file); soot_max is engine-relative: the shipped value times " + num(soot_ratio, "%.4g") +
        ", the mean steady NN soot over the identification grid on this plant over the same on DieselAirpath "
        "(resources/lpv/lpv_tables.txt). Every other value is absolute: the weights price NOx [ppm], soot [%] and fuel [mg] the same "
        "way on any engine, the horizons and sample times are the controller's. The " + airpath_summary + ".";
    for (const char* t : {"baseline", "empc_a", "empc_b", "empc_c", "empc_d"})
      write_text(dir / "tunings" / (std::string(t) + ".ssv"), tuning_ssv(res / "hierarchicalmpc" / (std::string(t) + ".ssv"), soot_ratio, airpath.values, rule));

    // 6. The step/ramp case at the same relative operating point.
    write_text(dir / "cycles" / "step_ramp.csv",
               retarget_step_ramp(datadir::cycles_dir() / "step_ramp.csv", res / "calibration", dir / "calibration"));

    // 7. The closed loop.
    const std::string physics_note =
        same_engine ? ""
                    : "second opinion left out: EmissionsPhysics is calibrated for the DieselAirpath engine (its NOx and soot "
                      "constants C_N, A_f are fitted at that engine's reference point, docs/emissionsphysics.md), so on " +
                          plant_fmu->model_description().model_name + " it is no second opinion on this engine";
    write_text(dir / "closed_loop.ssd", closed_loop_ssd(res / "systems" / "closed_loop.ssd", "plant/" + plant_name, same_engine,
                                                        nn_binding, physics_note));

    // 8. What was done, and how to run the study.
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    const std::string paper = "dieselmpc paper --system " + (dir / "closed_loop.ssd").string() + " --tuning-dir " +
                              (dir / "tunings").string() + " --calibration " + (dir / "calibration").string() +
                              " --step-ramp " + (dir / "cycles" / "step_ramp.csv").string() + " --out " + (dir / "study").string();
    std::ostringstream md;
    md << "# Retargeted to " << plant_name << "\n\nMade by `" << o.command_line << "` (" << (o.coarse ? "coarse grids, " : "")
       << (o.keep_nn ? "the shipped NN kept" : "NN retrained, " + std::to_string(epochs_trained) + " epochs") << ") in "
       << num(wall, "%.0f") << " s wall, " << num(process_cpu_seconds() - cpu0, "%.0f") << " s CPU of this process (load average "
       << num(load_start, "%.1f") << " -> " << num(load_average_1min(), "%.1f") << ").\n\n"
       << "Run the study:\n\n    " << paper << "\n\n## Steps\n";
    for (const auto& l : record) md << l << "\n";
    md << "\n## Files (all paths inside this folder are relative)\n"
       << "- `plant/" << plant_name << "`: the plant, copied\n"
       << "- `calibration/`: full-load curve, torque<->fuel map, baseline EGR/VGT targets (headers: the plant's ranges, how "
          "the steady states were found)\n"
       << (o.keep_nn ? "- NN: the shipped weights (packed in EmissionsNN.fmu)\n"
                     : "- `systems/test_cell.ssd`, `dyno/`: the test cell on this plant and its datasets\n"
                       "- `nn/`: the retrained NN (weights, report), bound by `nn/nn.ssv`\n")
       << "- `lpv/lpv_tables.txt`: LPV models identified on this plant with the loop's NN\n"
       << "- `tunings/`: the five tunings; soot_max = shipped x " << num(soot_ratio, "%.4g")
       << " (engine-relative, see each file's comment), everything else absolute\n"
       << "- `cycles/step_ramp.csv`: the step/ramp case at the same relative operating point; the WHTC and FTP are "
          "denormalised from `calibration/` by `paper --calibration`\n"
       << "- `closed_loop.ssd`: the project's closed loop with this plant; "
       << (same_engine ? "the physics second opinion kept (the plant is DieselAirpath, same GUID)" : physics_note) << "\n"
       << "- " << airpath_summary << " (written into every tuning)\n";
    write_text(dir / "retarget.md", md.str());
    say("wrote " + (dir / "retarget.md").string());
    std::cout << "run the study: " << paper << "\n";
    return 0;
  } catch (const UsageError&) {
    throw;
  } catch (const std::exception& e) {
    std::cerr << "dieselmpc retarget: " << step << ": " << e.what() << "\n";
    return 1;
  }
}

}  // namespace dieselmpc::retarget
