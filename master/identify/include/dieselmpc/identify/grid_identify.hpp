// The identification over the grid: one co-simulation per operating point, run by a pool of std::threads
// (each point on its own FMU instances of one shared System), fitted, and assembled into an LpvTable.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/identify/least_squares.hpp"
#include "dieselmpc/identify/plant_mapping.hpp"
#include "dieselmpc/identify/point_run.hpp"
#include "dieselmpc/lpv/lpv_table.hpp"

namespace dieselmpc::identify {

// The operating points and their baseline actuator positions.
struct Baseline {
  std::vector<double> N_e_rpm, w_inj_mg;
  std::function<std::pair<double, double>(double N_e_rpm, double w_inj_mg)> positions;  // (u_egr, u_vgt % open)
  std::string source;  // e.g. "resources/calibration/baseline_calibration.csv" or "provisional (...)"
};

// Before the calibration lands: the calibration's default grid (9 speeds × 11 fuels) and constant positions.
inline constexpr double kProvisionalEgr_pct = 20.0, kProvisionalVgt_pct = 60.0;
Baseline provisional_baseline();

struct GridConfig {
  SystemConfig system;
  ExcitationConfig excitation;
  LsOptions ls;
  Baseline baseline;
  int threads = 2;
  std::vector<std::pair<int, int>> only;  // when non-empty: identify only these grid points
  std::string command;                    // the command line, for the table header
  std::function<void(const std::string&)> progress;  // one line per finished point (may be empty)
};

struct PointResult {
  OperatingPoint op;
  bool ok = false;
  std::string error;
  EmissionsFit emissions;
  AirpathFit airpath;
  double wall_s = 0;
  double lambda_ss = 0;  // the plant's λ_O at the steady state (0: the plant has none)
  std::optional<std::pair<int, int>> filled_from;  // failed point: the table holds this point's models
  std::vector<std::string> plant_notes;             // what the plant applied differently (PointRecord::notes)
};

struct GridResult {
  hierarchicalmpc::LpvTable table;
  std::vector<PointResult> points;  // index i * n_fuel + j (or in `only` order)
  double wall_s = 0;
  int threads = 0;
  std::string soot_lambda_note;  // where the table's soot(λ) curve came from, or why it has none (report block)
  int failed() const;
  std::vector<std::string> warnings() const;  // one line per flagged / failed point
};

// Fits one recorded point (exposed for the tests).
PointResult fit_point(const OperatingPoint& op, const PointRecord& rec, const LsOptions& ls);

GridResult identify_grid(const GridConfig& cfg);

// The table file (written with the LPV library) followed by a comment block: settings, then one line per
// point with condition numbers and flags (UNSTABLE, ILL-CONDITIONED, FAILED). The LPV reader skips comments.
// Gives the table the soot row's λ term: the curve and each point's λ_ss (a failed point's from the point it was
// filled from). Throws std::invalid_argument when an identified point has no λ_ss (the plant has no lambda_O).
// A path as the report names it: relative to the working directory when it lies inside it (the repository
// root, where the shipped tables are made), so a shipped file names no machine's absolute paths.
std::string report_path(const std::string& path);

// The point whose steady state stands for p in the table: p itself, or for a failed point the one it was filled from
// (p itself when it has none).
const PointResult& table_source(const GridResult& r, const PointResult& p);
void attach_soot_lambda(GridResult& r, const hierarchicalmpc::SootLambdaCurve& curve);

std::string table_file_text(const GridConfig& cfg, const GridResult& r);
void write_table_file(const std::string& path, const GridConfig& cfg, const GridResult& r);

}  // namespace dieselmpc::identify
