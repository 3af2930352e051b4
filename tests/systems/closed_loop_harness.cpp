#include "closed_loop_harness.hpp"
#include "dieselmpc/test_paths.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/system/ssp.hpp"
#include "dieselmpc/test_support/in_process_units.hpp"

namespace fs = std::filesystem;
namespace ms = dieselmpc::master;

namespace dieselmpc::systems_test {
namespace {
std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error("cannot read " + p.string());
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A run folder per process and tuning: the .ssd, the FMUs (symlinks) and the .ssv side by side.
fs::path layout(const std::string& tuning) {
  const fs::path dir = fs::temp_directory_path() / ("dmpc_systems_" + std::to_string(::getpid()) + "_" + tuning);
  fs::create_directories(dir);
  for (const char* f : {"DieselAirpath", "EmissionsNN", "EmissionsPhysics", "HierarchicalMPC"}) {
    const fs::path link = dir / (std::string(f) + ".fmu");
    if (!fs::exists(link)) fs::create_symlink(fs::path(DMPC_TEST_FMU_DIR) / (std::string(f) + ".fmu"), link);
  }
  const fs::path ssv = fs::path(DMPC_TEST_SOURCE_DIR) / "resources/hierarchicalmpc" / (tuning + ".ssv");
  fs::copy_file(ssv, dir / ssv.filename(), fs::copy_options::overwrite_existing);
  std::string ssd = read_text(fs::path(DMPC_TEST_SOURCE_DIR) / "resources/systems/closed_loop.ssd");
  // The shipped file binds the baseline tuning (by a path relative to it): bind the copy next to it.
  const auto end = ssd.find("baseline.ssv\"");
  const auto begin = end == std::string::npos ? end : ssd.rfind("source=\"", end);
  if (begin == std::string::npos) throw std::runtime_error("closed_loop.ssd: no ParameterBinding of baseline.ssv");
  ssd.replace(begin, end + 13 - begin, "source=\"" + tuning + ".ssv\"");
  std::ofstream(dir / "closed_loop.ssd") << ssd;
  return dir / "closed_loop.ssd";
}
}  // namespace

std::string TrackingFigures::summary() const {
  std::ostringstream s;
  s << "p_im " << p_im_kPa << " / adj " << p_im_adj_kPa << " (trg " << p_im_trg_kPa << ") kPa, chi_egr "
    << chi_egr_pct << " / adj " << chi_egr_adj_pct << " (trg " << chi_egr_trg_pct << ") %; max |err| "
    << p_im_max_err_kPa << " kPa, " << chi_egr_max_err_pct << " %; travel EGR " << u_egr_travel_pct << " %, VGT "
    << u_vgt_travel_pct << " %; final u_egr " << u_egr_pct << " %, u_vgt " << u_vgt_pct << " %; limited "
    << airpath_limited_s << " s";
  return s.str();
}

TrackingFigures run_tracking(const TrackingRun& run) {
  // The units in-process (no dlopen): this is the loop's tracking, not the FMU binaries (test_strict_importer.cpp).
  const dieselmpc::test_support::UnitsInProcess in_process;
  const ms::System sys = ms::load_ssd(layout(run.tuning));
  ms::ExecutionOptions options;
  options.stop = run.stop_s, options.step = 0.05;
  ms::Execution exe(sys, options);
  exe.set_input("N_e", run.N_e_rpm);
  exe.set_input("w_inj_trg", run.w_inj_trg_mg);
  const auto p = exe.add_signal("plant.p_im"), chi = exe.add_signal("plant.chi_egr");
  const auto p_adj = exe.add_signal("mpc.p_im_adj"), chi_adj = exe.add_signal("mpc.chi_egr_adj");
  const auto p_trg = exe.add_signal("mpc.p_im_trg"), chi_trg = exe.add_signal("mpc.chi_egr_trg");
  const auto ue = exe.add_signal("mpc.u_egr"), uv = exe.add_signal("mpc.u_vgt");
  const auto lim = exe.add_signal("mpc.airpath_limited");
  const auto st_e = exe.add_signal("mpc.empc_status"), st_f = exe.add_signal("mpc.airpath_ff_status"),
             st_b = exe.add_signal("mpc.airpath_fb_status");
  const auto fb_e = exe.add_signal("mpc.empc_fallback_count"), fb_a = exe.add_signal("mpc.airpath_fallback_count");
  exe.initialize();
  TrackingFigures f;
  const double t_window = run.stop_s - run.settle_window_s;
  double last_e = exe.value(ue), last_v = exe.value(uv), n = 0;
  while (exe.step()) {
    if (exe.value(st_e) != 0 || exe.value(st_f) != 0 || exe.value(st_b) != 0) f.qp_not_optimal_samples += 1;
    if (exe.time() > t_window + 1e-9) {
      const double ep = exe.value(p) - exe.value(p_adj), ec = exe.value(chi) - exe.value(chi_adj);
      f.p_im_max_err_kPa = std::max(f.p_im_max_err_kPa, std::abs(ep));
      f.chi_egr_max_err_pct = std::max(f.chi_egr_max_err_pct, std::abs(ec));
      f.p_im_mean_err_kPa += ep;
      f.chi_egr_mean_err_pct += ec;
      n += 1;
      f.u_egr_travel_pct += std::abs(exe.value(ue) - last_e);
      f.u_vgt_travel_pct += std::abs(exe.value(uv) - last_v);
      if (exe.value(lim) != 0) f.airpath_limited_s += exe.step_size();
    }
    last_e = exe.value(ue);
    last_v = exe.value(uv);
  }
  exe.finish();
  f.p_im_mean_err_kPa = std::abs(f.p_im_mean_err_kPa / std::max(n, 1.0));
  f.chi_egr_mean_err_pct = std::abs(f.chi_egr_mean_err_pct / std::max(n, 1.0));
  f.u_egr_pct = exe.value(ue);
  f.u_vgt_pct = exe.value(uv);
  f.p_im_kPa = exe.value(p);
  f.p_im_adj_kPa = exe.value(p_adj);
  f.p_im_trg_kPa = exe.value(p_trg);
  f.chi_egr_pct = exe.value(chi);
  f.chi_egr_adj_pct = exe.value(chi_adj);
  f.chi_egr_trg_pct = exe.value(chi_trg);
  f.fallbacks = exe.value(fb_e) + exe.value(fb_a);
  std::error_code ec;
  fs::remove_all(fs::temp_directory_path() / ("dmpc_systems_" + std::to_string(::getpid()) + "_" + run.tuning), ec);
  return f;
}

}  // namespace dieselmpc::systems_test
