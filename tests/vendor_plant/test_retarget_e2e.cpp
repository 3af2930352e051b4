// End to end on the second plant (issue 14 item 5), as a user runs it: `dieselmpc retarget --coarse` on
// VendorEngine.fmu (its own test cell and a network trained on it: with --keep-nn our network would read a loop it
// covers at 0.4-0.7 %, so the NOx cases would judge its extrapolation, docs/vendor_plant.md "Session 12"), then the
// shortened study with the command retarget prints (docs/retarget.md), and the closed loop's behaviour checked from
// the study's time series:
//   - the airpath MPC tracks: on the step/ramp plateaus, p_im and chi_egr settle on the controller's targets
//     (p_im_adj, chi_egr_adj) within kPlateauPimTol_kPa / kPlateauChiTol_pct;
//   - no actuator limit cycle at idle: over the cycle's idle phases, the EGR and VGT commands spend less than
//     kIdleMaxOscillationPct of the time in a sustained oscillation (at least kOscillationMinRun successive
//     reversals of direction, each move larger than kOscillationMovePct: >= 0.5 s of chatter);
//   - the actuators are not parked at their limits most of the time (as before retargeting: 97 % of the
//     step/ramp, docs/vendor_plant.md);
//   - EMPC-B lowers cumulative NOx against the baseline on the step/ramp and on the shortened WHTC.
// One process runs the pipeline once, five gtest cases check it; ctest runs them as vendor_plant.retarget_e2e and
// vendor_plant.retarget_e2e_acceptance (label vendor_plant_e2e: `ctest -L vendor_plant_e2e`; CMakeLists.txt).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/kpi/idle.hpp"
#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/test_support/shell.hpp"

namespace fs = std::filesystem;

namespace {

// Stated tolerances (docs/vendor_plant.md, "End-to-end test").
constexpr double kPlateauPimTol_kPa = 3.0;     // |mean(p_im - p_im_adj)| over each plateau's last 5 s
constexpr double kPlateauChiTol_pct = 1.5;     // |mean(chi_egr - chi_egr_adj)| likewise, %-points
constexpr double kOscillationMovePct = 0.25;   // a move that counts in an oscillation, %-points per 0.05 s
constexpr int kOscillationMinRun = 10;         // successive reversals that make it sustained (0.5 s)
constexpr double kIdleMaxOscillationPct = dieselmpc::kpi::kIdleOscillationLimitPct;  // share of the idle time, per actuator
constexpr double kMaxAtLimitPct = 50.0;        // share of the step/ramp with an actuator at a limit
constexpr double kStepRampWarmup_s = 30.0, kCycleWarmup_s = 100.0;

using dieselmpc::test_support::run_shell;

std::string tail(const std::string& s, std::size_t n = 4000) { return s.size() > n ? "..." + s.substr(s.size() - n) : s; }

struct Series {
  dieselmpc::csv::Table t;
  explicit Series(const fs::path& p) : t(dieselmpc::csv::read_csv(p)) {}
  const std::vector<double>& operator[](const char* name) const { return t.column(name); }
};

// Mean of (a - b) over rows with t0 <= time < t1.
double mean_difference(const Series& s, const char* a, const char* b, double t0, double t1) {
  const auto &t = s["time"], &x = s[a], &y = s[b];
  double sum = 0.0;
  int n = 0;
  for (std::size_t i = 0; i < t.size(); ++i)
    if (t[i] >= t0 && t[i] < t1) {
      sum += x[i] - y[i];
      ++n;
    }
  EXPECT_GT(n, 0) << a << " " << t0 << ".." << t1;
  return n ? sum / n : NAN;
}

double cumulative(const Series& s, const char* name, double from_s) {
  const auto &t = s["time"], &x = s[name];
  double sum = 0.0;
  for (std::size_t i = 1; i < t.size(); ++i)
    if (t[i] > from_s) sum += x[i] * (t[i] - t[i - 1]);
  return sum;
}

double at_limit_pct(const Series& s, double from_s) {
  const auto &t = s["time"], &egr = s["mpc.u_egr"], &vgt = s["mpc.u_vgt"];
  int n = 0, at = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] < from_s) continue;
    ++n;
    at += egr[i] <= 0.5 || egr[i] >= 99.5 || vgt[i] <= 20.5 || vgt[i] >= 99.5;  // the airpath MPC's limits
  }
  return n ? 100.0 * at / n : NAN;
}

struct Idle {
  double seconds = 0, egr_oscillating_pct = 0, vgt_oscillating_pct = 0;
};
// Idle phases and sustained oscillation as kpi::idle_oscillation defines them (the speed within 10 rpm of its 2 %
// quantile for at least 3 s, the first second skipped; runs of >= kOscillationMinRun reversals, moves >
// kOscillationMovePct).
Idle idle_behaviour(const Series& s, double from_s) {
  dieselmpc::kpi::IdleOscillationOptions o;
  o.window = dieselmpc::kpi::Window::after_warmup(from_s);
  o.min_move = kOscillationMovePct;
  o.min_reversals = kOscillationMinRun;
  const auto egr = dieselmpc::kpi::idle_oscillation(s["time"], s["N_e"], s["mpc.u_egr"], o);
  const auto vgt = dieselmpc::kpi::idle_oscillation(s["time"], s["N_e"], s["mpc.u_vgt"], o);
  return {egr.idle_s, egr.oscillating_pct, vgt.oscillating_pct};
}

// The pipeline runs once per process (retarget, then the study); every test below reads its outputs.
class VendorPlantEndToEnd : public ::testing::Test {
 protected:
  struct Study {
    bool ok = false;
    std::string failure;
    std::unique_ptr<Series> sr_base, sr_b, cy_base, cy_b;
  };
  static Study& study() {
    static Study s = run_pipeline();
    return s;
  }
  void SetUp() override {
    if (!study().ok) GTEST_FAIL() << study().failure;
  }

 private:
  static Study run_pipeline() {
    Study r;
    // Each ctest of this binary runs the pipeline in a folder of its own (DMPC_E2E_WORK_DIR in its environment), so
    // the two can run in parallel.
    const char* own = std::getenv("DMPC_E2E_WORK_DIR");
    const fs::path work = own && *own ? fs::path(own) : fs::path(DMPC_TEST_BUILD_DIR "/tests/vendor_plant/retarget_e2e"), dir = work / "retarget", out_dir = work / "study";
    fs::remove_all(work);
    fs::create_directories(work);
    const std::string cli = DMPC_TEST_CLI;
    std::string out;
    // 1. retarget: calibrate through FMI, the test cell and a network trained on it, identify, tunings, the ready
    //    system (coarse grid, 60-point dyno, 300 s transient: a test's time budget)
    if (run_shell(cli + " retarget --plant " + std::string(DMPC_TEST_VENDOR_FMU) + " --out " + dir.string() +
                " --coarse --threads 2 --quiet --fmu-dir " + std::string(DMPC_TEST_FMU_DIR),
            out) != 0) {
      r.failure = "retarget failed:\n" + tail(out);
      return r;
    }
    for (const char* f : {"closed_loop.ssd", "nn/emissions_nn.weights", "tunings/baseline.ssv", "tunings/empc_b.ssv",
                          "lpv/lpv_tables.txt", "calibration/baseline_calibration.csv", "cycles/step_ramp.csv",
                          "retarget.md"})
      if (!fs::exists(dir / f)) {
        r.failure = std::string(f) + " missing; retarget said:\n" + tail(out);
        return r;
      }
    // 2. the study as retarget.md says to run it, shortened: step/ramp and 300 s of the WHTC, baseline and EMPC-B
    if (run_shell(cli + " paper --system " + (dir / "closed_loop.ssd").string() + " --tuning-dir " + (dir / "tunings").string() +
                " --calibration " + (dir / "calibration").string() + " --step-ramp " +
                (dir / "cycles/step_ramp.csv").string() + " --scenarios step_ramp,whtc --tunings baseline,empc_b" +
                " --duration 300 --jobs 2 --no-figures --quiet --out " + out_dir.string(),
            out) != 0) {
      r.failure = "paper failed:\n" + tail(out);
      return r;
    }
    r.sr_base = std::make_unique<Series>(out_dir / "runs/step_ramp_baseline.csv");
    r.sr_b = std::make_unique<Series>(out_dir / "runs/step_ramp_empc_b.csv");
    r.cy_base = std::make_unique<Series>(out_dir / "runs/whtc_baseline.csv");
    r.cy_b = std::make_unique<Series>(out_dir / "runs/whtc_empc_b.csv");
    r.ok = true;
    return r;
  }
};

// Tracking on the step/ramp plateaus (last 5 s of each level; docs/cycles.md's case at the plant's relative
// operating point).
TEST_F(VendorPlantEndToEnd, TracksTheTargetsOnTheStepRampPlateaus) {
  for (const Series* s : {study().sr_base.get(), study().sr_b.get()})
    for (auto [a, b] : {std::pair{5.0, 10.0}, {20.0, 25.0}, {35.0, 40.0}, {65.0, 70.0}}) {
      const double t0 = kStepRampWarmup_s + a, t1 = kStepRampWarmup_s + b;
      EXPECT_LT(std::abs(mean_difference(*s, "plant.p_im", "mpc.p_im_adj", t0, t1)), kPlateauPimTol_kPa)
          << s->t.source << " plateau " << a << ".." << b << " s";
      EXPECT_LT(std::abs(mean_difference(*s, "plant.chi_egr", "mpc.chi_egr_adj", t0, t1)), kPlateauChiTol_pct)
          << s->t.source << " plateau " << a << ".." << b << " s";
    }
}

TEST_F(VendorPlantEndToEnd, ActuatorsAreNotParkedAtTheirLimits) {
  for (const Series* s : {study().sr_base.get(), study().sr_b.get()})
    EXPECT_LT(at_limit_pct(*s, kStepRampWarmup_s), kMaxAtLimitPct) << s->t.source;
}

TEST_F(VendorPlantEndToEnd, EmpcBLowersStepRampNox) {
  const double base = cumulative(*study().sr_base, "nn.NOx", kStepRampWarmup_s);
  EXPECT_GT(base, 0.0);  // a real NOx level, not a clipped network
  EXPECT_LT(cumulative(*study().sr_b, "nn.NOx", kStepRampWarmup_s), base);
}

// Acceptance criteria of issue 14 item 5 that the pipeline did not meet at s5-retarget (docs/vendor_plant.md):
// registered as their own ctest, vendor_plant.retarget_e2e_acceptance.
TEST_F(VendorPlantEndToEnd, NoActuatorLimitCycleAtIdle) {
  for (const Series* s : {study().cy_base.get(), study().cy_b.get()}) {
    const Idle idle = idle_behaviour(*s, kCycleWarmup_s);
    EXPECT_GT(idle.seconds, 20.0) << s->t.source << ": the shortened WHTC has idle phases";
    EXPECT_LT(idle.egr_oscillating_pct, kIdleMaxOscillationPct) << s->t.source << ": EGR command limit-cycles at idle";
    EXPECT_LT(idle.vgt_oscillating_pct, kIdleMaxOscillationPct) << s->t.source << ": VGT command limit-cycles at idle";
  }
}

TEST_F(VendorPlantEndToEnd, EmpcBLowersCycleNox) {
  EXPECT_LT(cumulative(*study().cy_b, "nn.NOx", kCycleWarmup_s), cumulative(*study().cy_base, "nn.NOx", kCycleWarmup_s));
}

}  // namespace
