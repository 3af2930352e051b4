#include "dieselmpc/calibration/tables.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

#include "dieselmpc/csv/csv_table.hpp"

namespace dieselmpc::calibrate {
namespace {

constexpr double kRadPerRpm = 2.0 * std::numbers::pi / 60.0;

// A table file split into its header ('# key: value' lines before the name row) and its numeric rows,
// keeping the line number of every row for error messages.
struct RawTable {
  std::string file;
  TableHeader header;
  csv::Table table;
  std::vector<std::size_t> row_line;  // 1-based line of each data row
};

[[noreturn]] void fail(const std::string& file, std::size_t line, const std::string& what) {
  throw TableError(file + ":" + std::to_string(line) + ": " + what);
}

RawTable read_raw(const std::filesystem::path& path, const std::vector<std::string>& columns) {
  RawTable r;
  r.file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw TableError(r.file + ": cannot open calibration table");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();

  // Header lines and the line numbers of the data rows (the row after the name and unit rows).
  std::istringstream lines(text);
  std::string line;
  std::size_t n = 0, non_comment = 0;
  bool in_header = true;
  while (std::getline(lines, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto first = line.find_first_not_of(" \t");
    if (first == std::string::npos) continue;
    if (line[first] == '#') {
      if (!in_header) continue;
      std::string body = line.substr(first + 1);
      if (!body.empty() && body[0] == ' ') body.erase(0, 1);
      const auto colon = body.find(": ");
      if (r.header.title.empty() && r.header.entries.empty() && r.header.command.empty() &&
          colon == std::string::npos) {
        r.header.title = body;
      } else if (colon != std::string::npos) {
        const std::string key = body.substr(0, colon), value = body.substr(colon + 2);
        if (key == "command") r.header.command = value;
        else if (key == "version") r.header.version = value;
        else r.header.entries.emplace_back(key, value);
      }
      continue;
    }
    in_header = false;
    if (++non_comment > 2) r.row_line.push_back(n);
  }
  try {
    csv::ReadOptions o;
    o.unit_row = csv::UnitRow::Present;
    o.use_sidecar = false;
    r.table = csv::parse_csv(text, r.file, o);
  } catch (const csv::CsvError& e) {
    throw TableError(e.what());
  }
  if (r.header.command.empty()) fail(r.file, 1, "missing '# command: ...' header line");
  for (const auto& c : columns)
    if (!r.table.find(c)) fail(r.file, 1, "missing column '" + c + "'");
  if (r.table.rows() != r.row_line.size()) fail(r.file, n, "row count mismatch while reading");
  if (r.table.rows() == 0) fail(r.file, n, "no data rows");
  for (std::size_t c = 0; c < r.table.cols(); ++c)
    for (std::size_t i = 0; i < r.table.rows(); ++i)
      if (!std::isfinite(r.table.data[c][i]))
        fail(r.file, r.row_line[i], "column '" + r.table.names[c] + "' is not finite");
  return r;
}

std::vector<std::string> header_lines(const TableHeader& h) {
  std::vector<std::string> out;
  out.push_back(h.title.empty() ? "dieselmpc calibration table" : h.title);
  out.push_back("command: " + (h.command.empty() ? std::string("(unknown)") : h.command));
  out.push_back("version: " + (h.version.empty() ? std::string("(unknown)") : h.version));
  for (const auto& [k, v] : h.entries) out.push_back(k + ": " + v);
  return out;
}

// Extracts a rectangular (speed-major) grid from long-format rows; checks that row r is at (r / ny, r % ny).
void grid_axes(const RawTable& r, const std::string& xname, const std::string& yname, std::vector<double>& x,
               std::vector<double>& y) {
  const auto& xs = r.table.column(xname);
  const auto& ys = r.table.column(yname);
  x.clear();
  y.clear();
  for (std::size_t i = 0; i < xs.size() && xs[i] == xs[0]; ++i) y.push_back(ys[i]);
  const std::size_t ny = y.size();
  if (xs.size() % ny != 0)
    fail(r.file, r.row_line.back(), "grid is not rectangular: " + std::to_string(xs.size()) + " rows for " +
                                         std::to_string(ny) + " " + yname + " values");
  for (std::size_t i = 0; i < xs.size(); i += ny) x.push_back(xs[i]);
  for (std::size_t i = 0; i < xs.size(); ++i) {
    const double xe = x[i / ny], ye = y[i % ny];
    if (xs[i] != xe || ys[i] != ye)
      fail(r.file, r.row_line[i], "grid is not rectangular or not sorted: expected " + xname + " = " +
                                      csv::format_number(xe) + ", " + yname + " = " + csv::format_number(ye));
    if (i % ny > 0 && !(ys[i] > ys[i - 1])) fail(r.file, r.row_line[i], yname + " is not strictly increasing");
    if (i >= ny && i % ny == 0 && !(xs[i] > xs[i - ny]))
      fail(r.file, r.row_line[i], xname + " is not strictly increasing");
  }
  if (x.size() < 2 || y.size() < 2) fail(r.file, r.row_line.back(), "a grid needs at least 2 values per axis");
}

// Position of v on an increasing axis: index i and weight t with v ~ a[i] (1 - t) + a[i+1] t, clamped.
std::pair<std::size_t, double> locate(const std::vector<double>& a, double v) {
  if (v <= a.front()) return {0, 0.0};
  if (v >= a.back()) return {a.size() - 2, 1.0};
  const std::size_t i = std::upper_bound(a.begin(), a.end(), v) - a.begin() - 1;
  return {i, (v - a[i]) / (a[i + 1] - a[i])};
}

double lerp1(const std::vector<double>& x, const std::vector<double>& y, double v) {
  const auto [i, t] = locate(x, v);
  return y[i] + t * (y[i + 1] - y[i]);
}

void check_axis(const std::vector<double>& a, const char* what) {
  if (a.size() < 2) throw TableError(std::string(what) + ": at least 2 values needed");
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!std::isfinite(a[i])) throw TableError(std::string(what) + ": not finite");
    if (i > 0 && !(a[i] > a[i - 1])) throw TableError(std::string(what) + ": not strictly increasing");
  }
}

}  // namespace

std::string limits_to_string(unsigned m) {
  if (m == 0) return "none";
  std::string s;
  auto add = [&](unsigned bit, const char* name) {
    if (!(m & bit)) return;
    if (!s.empty()) s += '+';
    s += name;
  };
  add(kLimitSmoke, "smoke");
  add(kLimitPem, "p_em");
  add(kLimitTurbo, "n_t");
  add(kLimitFuel, "fuel");
  add(kLimitStruggled, "struggled");
  add(kLimitPlant, "plant");
  return s;
}

std::string TableHeader::get(const std::string& key) const {
  if (key == "command") return command;
  if (key == "version") return version;
  for (const auto& [k, v] : entries)
    if (k == key) return v;
  return "";
}

// ------------------------------------------------------------------------------------------- Grid2D
Grid2D::Grid2D(std::vector<double> x, std::vector<double> y, std::vector<double> v)
    : x_(std::move(x)), y_(std::move(y)), v_(std::move(v)) {
  check_axis(x_, "Grid2D x axis");
  check_axis(y_, "Grid2D y axis");
  if (v_.size() != x_.size() * y_.size()) throw TableError("Grid2D: value count does not match the axes");
  for (double e : v_)
    if (!std::isfinite(e)) throw TableError("Grid2D: value not finite");
}

double Grid2D::operator()(double x, double y) const {
  const auto [i, s] = locate(x_, x);
  const auto [j, t] = locate(y_, y);
  const double a = at(i, j), b = at(i, j + 1), c = at(i + 1, j), d = at(i + 1, j + 1);
  return (1 - s) * ((1 - t) * a + t * b) + s * ((1 - t) * c + t * d);
}

// ---------------------------------------------------------------------------------------- full load
namespace {
const std::vector<std::string> kFullLoadColumns{"N_e",    "M_max",  "w_inj",   "u_egr", "u_vgt",
                                                "lambda_O", "p_em", "n_t",     "p_im",  "chi_egr",
                                                "M_motoring", "active_limits"};
const std::vector<std::string> kFullLoadUnits{"rpm", "N.m", "mg", "%", "%", "1", "kPa", "rpm", "kPa", "%", "N.m", "1"};
}  // namespace

FullLoadCurve::FullLoadCurve(std::vector<FullLoadPoint> points, TableHeader header)
    : pts_(std::move(points)), header_(std::move(header)) {
  if (pts_.size() < 2) throw TableError("full-load curve: at least 2 speeds needed");
  for (std::size_t i = 0; i < pts_.size(); ++i) {
    const auto& p = pts_[i];
    const std::string at = "full-load curve at N_e = " + csv::format_number(p.N_e_rpm) + " rpm: ";
    if (!std::isfinite(p.N_e_rpm) || !std::isfinite(p.M_max_Nm) || !std::isfinite(p.M_motoring_Nm) ||
        !std::isfinite(p.w_inj_mg))
      throw TableError(at + "value not finite");
    if (i > 0 && !(p.N_e_rpm > pts_[i - 1].N_e_rpm)) throw TableError(at + "speeds not strictly increasing");
    if (!(p.M_max_Nm > p.M_motoring_Nm)) throw TableError(at + "full-load torque not above the motoring torque");
  }
  for (const auto& p : pts_) {
    n_.push_back(p.N_e_rpm);
    m_.push_back(p.M_max_Nm);
    mot_.push_back(p.M_motoring_Nm);
    w_.push_back(p.w_inj_mg);
  }
  // Maximum power on the interpolated curve: P is quadratic in N on each linear torque segment.
  p_max_ = -1e300;
  for (std::size_t i = 0; i + 1 < pts_.size(); ++i) {
    const double n0 = pts_[i].N_e_rpm, n1 = pts_[i + 1].N_e_rpm;
    const double m0 = pts_[i].M_max_Nm, slope = (pts_[i + 1].M_max_Nm - m0) / (n1 - n0);
    std::vector<double> cand{n0, n1};
    // d/dN [N (m0 + slope (N - n0))] = m0 - slope n0 + 2 slope N = 0
    if (slope < 0) cand.push_back((slope * n0 - m0) / (2 * slope));
    for (double n : cand) {
      if (n < n0 || n > n1) continue;
      const double pk = power_kW(n);
      if (pk > p_max_) p_max_ = pk, n_pmax_ = n;
    }
  }
  m_peak_ = -1e300;
  for (const auto& p : pts_)
    if (p.M_max_Nm > m_peak_) m_peak_ = p.M_max_Nm, n_mmax_ = p.N_e_rpm;
}

double FullLoadCurve::N_e_min_rpm() const { return pts_.front().N_e_rpm; }
double FullLoadCurve::N_e_max_rpm() const { return pts_.back().N_e_rpm; }

namespace {
void check_speed(double n) {
  if (!std::isfinite(n)) throw TableError("full-load curve: engine speed not finite");
}
}  // namespace

double FullLoadCurve::M_max_Nm(double n) const { check_speed(n); return lerp1(n_, m_, n); }
double FullLoadCurve::motoring_torque_Nm(double n) const { check_speed(n); return lerp1(n_, mot_, n); }
double FullLoadCurve::fuel_max_mg(double n) const { check_speed(n); return lerp1(n_, w_, n); }
double FullLoadCurve::power_kW(double n) const {
  const double nc = std::clamp(n, N_e_min_rpm(), N_e_max_rpm());
  return M_max_Nm(nc) * nc * kRadPerRpm * 1e-3;
}

namespace {
// First speed scanning from `from` towards `to` at which power reaches `target`: the curve is sampled finely
// (power is piecewise quadratic, so 64 samples per table segment bracket every crossing but tangencies) and
// the bracket refined by bisection.
template <class P>
double first_crossing(P power, double from, double to, double target, std::size_t segments) {
  const std::size_t n = 64 * segments;
  double a = from;
  for (std::size_t k = 1; k <= n; ++k) {
    const double b = from + (to - from) * double(k) / double(n);
    if (power(b) >= target) {
      double lo = a, hi = b;  // power(lo) < target <= power(hi)
      for (int it = 0; it < 100 && std::abs(hi - lo) > 1e-9; ++it) {
        const double mid = 0.5 * (lo + hi);
        (power(mid) >= target ? hi : lo) = mid;
      }
      return hi;
    }
    a = b;
  }
  return to;
}
}  // namespace

double FullLoadCurve::lowest_speed_at_power_rpm(double fraction) const {
  const double target = fraction * p_max_;
  if (power_kW(N_e_min_rpm()) >= target) return N_e_min_rpm();
  return first_crossing([this](double n) { return power_kW(n); }, N_e_min_rpm(), N_e_max_rpm(), target, pts_.size());
}

double FullLoadCurve::highest_speed_at_power_rpm(double fraction) const {
  const double target = fraction * p_max_;
  if (power_kW(N_e_max_rpm()) >= target) return N_e_max_rpm();
  return first_crossing([this](double n) { return power_kW(n); }, N_e_max_rpm(), N_e_min_rpm(), target, pts_.size());
}

FullLoadCurve FullLoadCurve::load(const std::filesystem::path& file) {
  const RawTable r = read_raw(file, kFullLoadColumns);
  std::vector<FullLoadPoint> pts;
  const auto col = [&](const char* c) -> const std::vector<double>& { return r.table.column(c); };
  for (std::size_t i = 0; i < r.table.rows(); ++i) {
    FullLoadPoint p{};
    p.N_e_rpm = col("N_e")[i];
    p.M_max_Nm = col("M_max")[i];
    p.w_inj_mg = col("w_inj")[i];
    p.u_egr_pct = col("u_egr")[i];
    p.u_vgt_pct = col("u_vgt")[i];
    p.lambda_O = col("lambda_O")[i];
    p.p_em_kPa = col("p_em")[i];
    p.n_t_rpm = col("n_t")[i];
    p.p_im_kPa = col("p_im")[i];
    p.chi_egr_pct = col("chi_egr")[i];
    p.M_motoring_Nm = col("M_motoring")[i];
    const double lim = col("active_limits")[i];
    if (lim < 0 || lim > 63 || lim != std::floor(lim))
      fail(r.file, r.row_line[i], "active_limits must be an integer bit mask 0..63");
    p.active_limits = static_cast<unsigned>(lim);
    if (i > 0 && !(p.N_e_rpm > pts.back().N_e_rpm)) fail(r.file, r.row_line[i], "N_e is not strictly increasing");
    if (!(p.w_inj_mg > 0)) fail(r.file, r.row_line[i], "full-load fuel must be positive");
    if (!(p.M_max_Nm > p.M_motoring_Nm)) fail(r.file, r.row_line[i], "M_max is not above M_motoring");
    pts.push_back(p);
  }
  if (pts.size() < 2) fail(r.file, r.row_line.back(), "at least 2 speeds needed");
  return FullLoadCurve(std::move(pts), r.header);
}

void FullLoadCurve::save(const std::filesystem::path& file) const {
  TableHeader h = header_;
  // derived figures are recomputed, so a loaded curve saved again does not repeat them
  std::erase_if(h.entries, [](const auto& e) {
    return e.first == "N_e_Pmax_rpm" || e.first == "P_max_kW" || e.first == "N_e_Mmax_rpm" || e.first == "M_peak_Nm" ||
           e.first == "active_limits bits";
  });
  h.entries.emplace_back("N_e_Pmax_rpm", csv::format_number(n_pmax_));
  h.entries.emplace_back("P_max_kW", csv::format_number(p_max_));
  h.entries.emplace_back("N_e_Mmax_rpm", csv::format_number(n_mmax_));
  h.entries.emplace_back("M_peak_Nm", csv::format_number(m_peak_));
  // bit 32 is named only where it occurs (a plant FMU's cap), so the library's tables keep their header
  const bool plant_cap = std::any_of(pts_.begin(), pts_.end(), [](const auto& p) { return (p.active_limits & kLimitPlant) != 0; });
  h.entries.emplace_back("active_limits bits", std::string("1 smoke (lambda_O), 2 p_em, 4 n_t, 8 fuel, 16 optimiser struggled") +
                                                   (plant_cap ? ", 32 the plant's own fuel cap (it injected less than requested)" : ""));
  csv::Writer w(file, kFullLoadColumns, kFullLoadUnits, header_lines(h));
  w.set_significant_digits(10);
  for (const auto& p : pts_) {
    const double row[] = {p.N_e_rpm, p.M_max_Nm, p.w_inj_mg, p.u_egr_pct, p.u_vgt_pct, p.lambda_O, p.p_em_kPa,
                          p.n_t_rpm, p.p_im_kPa, p.chi_egr_pct, p.M_motoring_Nm, double(p.active_limits)};
    w.write_row(row);
  }
}

// --------------------------------------------------------------------------------------- torque map
TorqueFuelMap::TorqueFuelMap(Grid2D torque, std::vector<double> fuel_max, TableHeader header)
    : torque_(std::move(torque)), fuel_max_(std::move(fuel_max)), header_(std::move(header)) {
  if (fuel_max_.size() != torque_.x().size()) throw TableError("torque map: one full-load fuel per speed needed");
  for (std::size_t i = 0; i < fuel_max_.size(); ++i) {
    const std::string at = "torque map at N_e = " + csv::format_number(torque_.x()[i]) + " rpm: ";
    if (!(fuel_max_[i] > 0) || fuel_max_[i] > torque_.y().back())
      throw TableError(at + "full-load fuel outside the fuel axis");
    for (std::size_t j = 1; j < torque_.y().size(); ++j)
      if (torque_.y()[j - 1] < fuel_max_[i] && !(torque_.at(i, j) > torque_.at(i, j - 1)))
        throw TableError(at + "torque does not rise with fuel at w_inj = " + csv::format_number(torque_.y()[j]) +
                         " mg (below the full-load fuel)");
  }
}

double TorqueFuelMap::torque_Nm(double n, double w) const {
  if (!std::isfinite(n) || !std::isfinite(w)) throw TableError("torque map: input not finite");
  return torque_(n, w);
}

double TorqueFuelMap::fuel_max_mg(double n) const {
  if (!std::isfinite(n)) throw TableError("torque map: engine speed not finite");
  return lerp1(torque_.x(), fuel_max_, n);
}

double TorqueFuelMap::fuel_for_torque_mg(double n, double m) const {
  if (!std::isfinite(n) || !std::isfinite(m)) throw TableError("torque map: input not finite");
  const double w_max = fuel_max_mg(n);
  const auto& w = torque_.y();
  // At fixed speed the bilinear map is piecewise linear in fuel with breakpoints at the axis values. Walk the
  // pieces up to the full-load fuel and return the first crossing of m: monotone in m even if interpolating
  // between speed rows with different full-load fuels made a piece dip.
  double w_prev = w.front(), m_prev = torque_(n, w_prev);
  if (m <= m_prev) return std::max(0.0, w_prev);
  for (std::size_t j = 1; j < w.size() && w_prev < w_max; ++j) {
    const double w_next = std::min(w[j], w_max);
    const double m_next = torque_(n, w_next);
    // invariant: every torque on [w.front(), w_prev] is below m, in particular m_prev < m
    if (m_next >= m) return std::clamp(w_prev + (w_next - w_prev) * (m - m_prev) / (m_next - m_prev), 0.0, w_max);
    w_prev = w_next;
    m_prev = m_next;
  }
  return w_max;
}

TorqueFuelMap TorqueFuelMap::load(const std::filesystem::path& file) {
  const RawTable r = read_raw(file, {"N_e", "w_inj", "M_e", "w_inj_full_load"});
  std::vector<double> x, y;
  grid_axes(r, "N_e", "w_inj", x, y);
  const auto& m = r.table.column("M_e");
  const auto& fl = r.table.column("w_inj_full_load");
  std::vector<double> fuel_max(x.size());
  const std::size_t ny = y.size();
  for (std::size_t i = 0; i < x.size(); ++i) {
    fuel_max[i] = fl[i * ny];
    for (std::size_t j = 0; j < ny; ++j)
      if (fl[i * ny + j] != fuel_max[i])
        fail(r.file, r.row_line[i * ny + j], "w_inj_full_load differs within one speed");
    if (!(fuel_max[i] > 0) || fuel_max[i] > y.back())
      fail(r.file, r.row_line[i * ny], "w_inj_full_load outside the fuel axis");
    for (std::size_t j = 1; j < ny; ++j)
      if (y[j - 1] < fuel_max[i] && !(m[i * ny + j] > m[i * ny + j - 1]))
        fail(r.file, r.row_line[i * ny + j], "M_e does not rise with fuel below the full-load fuel");
  }
  return TorqueFuelMap(Grid2D(x, y, m), std::move(fuel_max), r.header);
}

void TorqueFuelMap::save(const std::filesystem::path& file) const {
  csv::Writer w(file, {"N_e", "w_inj", "M_e", "w_inj_full_load"}, {"rpm", "mg", "N.m", "mg"}, header_lines(header_));
  w.set_significant_digits(10);
  for (std::size_t i = 0; i < torque_.x().size(); ++i)
    for (std::size_t j = 0; j < torque_.y().size(); ++j) {
      const double row[] = {torque_.x()[i], torque_.y()[j], torque_.at(i, j), fuel_max_[i]};
      w.write_row(row);
    }
}

// ------------------------------------------------------------------------------------------ baseline
namespace {
const std::vector<std::string> kBaselineColumns{"N_e",  "w_inj", "u_egr", "u_vgt", "p_im_trg", "chi_egr_trg", "M_e",
                                                "lambda_O", "p_em", "n_t", "NOx", "soot", "bsfc", "full_load"};
const std::vector<std::string> kBaselineUnits{"rpm", "mg",  "%",   "%",     "kPa",   "%",     "N.m",
                                              "1",   "kPa", "rpm", "ppm",   "mg/m3", "g/kWh", "1"};
}  // namespace

BaselineCalibration::BaselineCalibration(std::vector<double> n, std::vector<double> w, std::vector<BaselinePoint> pts,
                                         TableHeader header)
    : n_(std::move(n)), w_(std::move(w)), pts_(std::move(pts)), header_(std::move(header)) {
  check_axis(n_, "baseline calibration N_e axis");
  check_axis(w_, "baseline calibration w_inj axis");
  if (pts_.size() != n_.size() * w_.size()) throw TableError("baseline calibration: point count does not match the grid");
  std::vector<double> e, v, p, c;
  for (std::size_t k = 0; k < pts_.size(); ++k) {
    const auto& q = pts_[k];
    const std::string at = "baseline calibration at N_e = " + csv::format_number(n_[k / w_.size()]) +
                           " rpm, w_inj = " + csv::format_number(w_[k % w_.size()]) + " mg: ";
    if (!(q.u_egr_pct >= 0 && q.u_egr_pct <= 100)) throw TableError(at + "u_egr outside 0..100 %");
    if (!(q.u_vgt_pct >= 0 && q.u_vgt_pct <= 100)) throw TableError(at + "u_vgt outside 0..100 %");
    if (!(q.p_im_trg_kPa > 0)) throw TableError(at + "p_im_trg not positive");
    if (!(q.chi_egr_trg_pct >= 0 && q.chi_egr_trg_pct < 100)) throw TableError(at + "chi_egr_trg outside 0..100 %");
    e.push_back(q.u_egr_pct), v.push_back(q.u_vgt_pct), p.push_back(q.p_im_trg_kPa), c.push_back(q.chi_egr_trg_pct);
  }
  egr_ = Grid2D(n_, w_, e);
  vgt_ = Grid2D(n_, w_, v);
  pim_ = Grid2D(n_, w_, p);
  chi_ = Grid2D(n_, w_, c);
}

namespace {
void check_finite2(double a, double b) {
  if (!std::isfinite(a) || !std::isfinite(b)) throw TableError("baseline calibration: input not finite");
}
}  // namespace

double BaselineCalibration::u_egr_pct(double n, double w) const { check_finite2(n, w); return egr_(n, w); }
double BaselineCalibration::u_vgt_pct(double n, double w) const { check_finite2(n, w); return vgt_(n, w); }
double BaselineCalibration::p_im_trg_kPa(double n, double w) const { check_finite2(n, w); return pim_(n, w); }
double BaselineCalibration::chi_egr_trg_pct(double n, double w) const { check_finite2(n, w); return chi_(n, w); }

BaselineCalibration BaselineCalibration::load(const std::filesystem::path& file) {
  const RawTable r = read_raw(file, kBaselineColumns);
  std::vector<double> x, y;
  grid_axes(r, "N_e", "w_inj", x, y);
  std::vector<BaselinePoint> pts;
  const auto col = [&](const char* c) -> const std::vector<double>& { return r.table.column(c); };
  for (std::size_t i = 0; i < r.table.rows(); ++i) {
    BaselinePoint q{};
    q.u_egr_pct = col("u_egr")[i];
    q.u_vgt_pct = col("u_vgt")[i];
    q.p_im_trg_kPa = col("p_im_trg")[i];
    q.chi_egr_trg_pct = col("chi_egr_trg")[i];
    q.M_e_Nm = col("M_e")[i];
    q.lambda_O = col("lambda_O")[i];
    q.p_em_kPa = col("p_em")[i];
    q.n_t_rpm = col("n_t")[i];
    q.NOx_ppm = col("NOx")[i];
    q.soot_mg_m3 = col("soot")[i];
    q.bsfc_g_kWh = col("bsfc")[i];
    const double fl = col("full_load")[i];
    if (fl != 0 && fl != 1) fail(r.file, r.row_line[i], "full_load must be 0 or 1");
    q.full_load = static_cast<int>(fl);
    if (!(q.u_egr_pct >= 0 && q.u_egr_pct <= 100)) fail(r.file, r.row_line[i], "u_egr outside 0..100 %");
    if (!(q.u_vgt_pct >= 0 && q.u_vgt_pct <= 100)) fail(r.file, r.row_line[i], "u_vgt outside 0..100 %");
    if (!(q.p_im_trg_kPa > 0)) fail(r.file, r.row_line[i], "p_im_trg must be positive");
    if (!(q.chi_egr_trg_pct >= 0 && q.chi_egr_trg_pct < 100)) fail(r.file, r.row_line[i], "chi_egr_trg outside 0..100 %");
    pts.push_back(q);
  }
  return BaselineCalibration(std::move(x), std::move(y), std::move(pts), r.header);
}

void BaselineCalibration::save(const std::filesystem::path& file) const {
  csv::Writer out(file, kBaselineColumns, kBaselineUnits, header_lines(header_));
  out.set_significant_digits(10);
  for (std::size_t k = 0; k < pts_.size(); ++k) {
    const auto& q = pts_[k];
    const double row[] = {n_[k / w_.size()], w_[k % w_.size()], q.u_egr_pct, q.u_vgt_pct, q.p_im_trg_kPa,
                          q.chi_egr_trg_pct, q.M_e_Nm, q.lambda_O, q.p_em_kPa, q.n_t_rpm, q.NOx_ppm,
                          q.soot_mg_m3, q.bsfc_g_kWh, double(q.full_load)};
    out.write_row(row);
  }
}

}  // namespace dieselmpc::calibrate
