// Where the study's time goes, from a `dieselmpc paper` output folder: summary.csv (wall time, doStep time
// per component, measured by the master) and each run's time series. Series written before issue 13 hold the
// controller's wall-clock QP times (mpc.empc_solve_time, mpc.airpath_solve_time), which give the QP share of
// the controller's doStep (a solve is counted where the time changes from one row to the next). The FMU no
// longer has these outputs (a replay from a restored FMU state cannot repeat them): it logs each instance's
// QP totals at fmi2Terminate (logEvents), and bench/hierarchicalmpc measures the QPs themselves; without the
// columns the QP share is printed as "-".
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "dieselmpc/csv/csv_table.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc;

namespace {

const char* kScenario[] = {"step_ramp", "ftp", "whtc"};
const char* kTuning[] = {"baseline", "empc_a", "empc_b", "empc_c", "empc_d"};

double solve_time_s(const csv::Table& t, const std::string& col) {
  if (!t.find(col)) return NAN;
  const auto& v = t.column(col);
  double sum = 0;
  for (std::size_t i = 1; i < v.size(); ++i)
    if (v[i] != v[i - 1]) sum += v[i];
  return sum;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: bench_paper_split OUT_DIR (a dieselmpc paper output folder)\n");
    return 2;
  }
  const fs::path dir = argv[1];
  try {
    const csv::Table s = csv::read_csv(dir / "summary.csv");
    std::printf("| run | simulated [s] | wall [s] | real-time factor | plant | NN | physics | controller | of which QPs | master + recording |\n");
    std::printf("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
    double tot_wall = 0, tot[6] = {0, 0, 0, 0, 0, 0};
    for (std::size_t r = 0; r < s.rows(); ++r) {
      const int sc = static_cast<int>(s.column("scenario")[r]), tu = static_cast<int>(s.column("tuning")[r]);
      const std::string name = std::string(kScenario[sc]) + "_" + kTuning[tu];
      const double wall = s.column("wall")[r];
      if (s.column("ok")[r] != 1.0) {
        std::printf("| %s | failed | %.2f | - | | | | | | |\n", name.c_str(), wall);
        continue;
      }
      const csv::Table series = csv::read_csv(dir / "runs" / (name + ".csv"));
      const double qp = solve_time_s(series, "mpc.empc_solve_time") + solve_time_s(series, "mpc.airpath_solve_time");
      const double part[6] = {s.column("do_step_plant")[r], s.column("do_step_nn")[r], s.column("do_step_physics")[r],
                              s.column("do_step_mpc")[r],  qp,                       s.column("master_and_recording")[r]};
      std::printf("| %s | %.0f | %.2f | %.0f |", name.c_str(), s.column("simulated")[r], wall, s.column("real_time_factor")[r]);
      for (double p : part)
        if (std::isfinite(p)) std::printf(" %.2f s (%.0f %%) |", p, 100 * p / wall);
        else std::printf(" - |");
      std::printf("\n");
      tot_wall += wall;
      for (int k = 0; k < 6; ++k) tot[k] += std::isfinite(part[k]) ? part[k] : 0;
    }
    std::printf("| all runs | | %.1f | |", tot_wall);
    for (double p : tot) std::printf(" %.1f s (%.0f %%) |", p, 100 * p / tot_wall);
    std::printf("\n");
    // The same split in thread CPU time (what the run itself used; wall time above counts other processes'
    // time on a shared machine), when the summary has it.
    if (s.find("cpu")) {
      std::printf("\nCPU time (run thread, CLOCK_THREAD_CPUTIME_ID); load average at the end of the study: %.2f\n\n",
                  s.rows() ? s.column("load_average")[0] : NAN);
      std::printf("| run | wall [s] | CPU [s] | plant | NN | physics | controller | master + recording |\n");
      std::printf("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
      double tot_cpu = 0, ctot[5] = {0, 0, 0, 0, 0};
      for (std::size_t r = 0; r < s.rows(); ++r) {
        if (s.column("ok")[r] != 1.0) continue;
        const int sc = static_cast<int>(s.column("scenario")[r]), tu = static_cast<int>(s.column("tuning")[r]);
        const double cpu = s.column("cpu")[r];
        const double part[5] = {s.column("do_step_cpu_plant")[r], s.column("do_step_cpu_nn")[r],
                                s.column("do_step_cpu_physics")[r], s.column("do_step_cpu_mpc")[r],
                                s.column("master_and_recording_cpu")[r]};
        std::printf("| %s_%s | %.2f | %.2f |", kScenario[sc], kTuning[tu], s.column("wall")[r], cpu);
        for (double p : part) std::printf(" %.2f s (%.0f %%) |", p, 100 * p / cpu);
        std::printf("\n");
        tot_cpu += cpu;
        for (int k = 0; k < 5; ++k) ctot[k] += part[k];
      }
      std::printf("| all runs | | %.1f |", tot_cpu);
      for (double p : ctot) std::printf(" %.1f s (%.0f %%) |", p, 100 * p / tot_cpu);
      std::printf("\n");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_paper_split: %s\n", e.what());
    return 1;
  }
  return 0;
}
