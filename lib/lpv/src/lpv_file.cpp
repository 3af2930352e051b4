#include "dieselmpc/lpv/lpv_file.hpp"

#include "dieselmpc/text/bounded_read.hpp"
#include "dieselmpc/text/number.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <istream>
#include <map>
#include <ostream>
#include <sstream>
#include <vector>

namespace dieselmpc::hierarchicalmpc {
namespace {

constexpr const char* kMagic = "dieselmpc-lpv";
// 2 (issue 12): the header's `emissions_state` line (linear or log state per emission). Version 1 files are still
// read, as linear states (what they are).
// 3 (issue 12, session 10): the soot row's λ term, the header's `soot_lambda_curve` and each point's
// `emissions.lambda_ss`. Written only for a table with the term (a table without it stays format 2, byte for byte).
constexpr int kVersion = 3;
constexpr int kOldestVersion = 1;
constexpr const char* kStateNames[2] = {"NOx", "soot"};

// The per-point entries: key, number of values. Order here is the order written.
struct Entry {
  const char* key;
  int count;
};
constexpr std::array<Entry, 15> kEntries{{
    {"emissions.A", 4},         {"emissions.B", 6},        {"emissions.x_ss", 2},
    {"emissions.sigma_x", 2},   {"emissions.u_ss", 3},     {"emissions.sigma_u", 3},
    {"emissions.fit_rms", 2},   {"emissions.spectral_radius", 1},
    {"airpath.A", 4},           {"airpath.B", 4},          {"airpath.B_f", 2},
    {"airpath.z_ss", 2},        {"airpath.v_ss", 2},       {"airpath.fit_rms", 2},
    {"airpath.spectral_radius", 1},
}};

// Format 3's per-point entry (after emissions.spectral_radius): the plant's λ_O at the point's steady state.
constexpr Entry kLambdaEntry{"emissions.lambda_ss", 1};

// Shortest text that reads back to the same double (round trip is exact).
template <class M>
void put_row_major(std::ostream& out, const M& m) {
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) out << ' ' << text::shortest(m(r, c));
}

template <class M>
void get_row_major(M& m, const std::vector<double>& v) {
  int k = 0;
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) m(r, c) = v[k++];
}

class Parser {
 public:
  Parser(std::istream& in, const std::string& name) : in_(in), name_(name) {}

  // Next non-blank, comment-stripped line split into tokens; false at end of input.
  bool next(std::vector<std::string>& tokens) {
    std::string line;
    while (std::getline(in_, line)) {
      ++line_;
      if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
      std::istringstream ss(line);
      tokens.clear();
      for (std::string t; ss >> t;) tokens.push_back(t);
      if (!tokens.empty()) return true;
    }
    if (in_.bad()) fail("read error");
    return false;
  }
  // The rest of the current raw line after its first token (used for the free-text command).
  [[noreturn]] void fail(const std::string& what) const {
    throw LpvError(name_ + ":" + std::to_string(line_) + ": " + what);
  }
  double number(const std::string& t, const std::string& what) const {
    double v = 0;
    const char* b = t.data();
    const char* e = t.data() + t.size();
    const auto r = std::from_chars(b, e, v);
    if (r.ec != std::errc() || r.ptr != e) fail("expected a number for " + what + ", got '" + t + "'");
    if (!std::isfinite(v)) fail(what + " is not finite ('" + t + "')");
    return v;
  }
  int integer(const std::string& t, const std::string& what) const {
    int v = 0;
    const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    if (r.ec != std::errc() || r.ptr != t.data() + t.size()) fail("expected an integer for " + what + ", got '" + t + "'");
    return v;
  }
  int line() const { return line_; }

 private:
  std::istream& in_;
  std::string name_;
  int line_ = 0;
};

// The names a header curve's messages use (format 3's `soot_lambda_curve` and `nox_egr_curve` share one layout:
// count, the abscissae strictly increasing, then the values).
struct CurveSyntax {
  const char* key;
  const char* x_name;        // one abscissa, in messages
  const char* y_name;        // one value
  const char* needs;         // what the line lists after the count
  const char* count_hint;    // appended to the count mismatch
  const char* not_increasing;
  bool x_positive;           // λ is; an EGR-rate deviation is not
};

// One header curve line `KEY K x_1 ... x_K y_1 ... y_K`; `given` if the file had the key already.
std::shared_ptr<const SootLambdaCurve> read_curve(const Parser& ps, const std::vector<std::string>& t, int version,
                                                  bool given, const CurveSyntax& c) {
  const std::string key = c.key;
  if (version < 3) ps.fail(key + " is a format 3 key (this file says format " + std::to_string(version) + ")");
  if (given) ps.fail(key + " given twice");
  if (t.size() < 2) ps.fail(key + " needs a count, " + c.needs);
  const int n = ps.integer(t[1], key + " count");
  if (n < 2 || static_cast<std::size_t>(2 * n) + 2 != t.size())
    ps.fail(key + " declares " + t[1] + " knots (at least 2) but lists " + std::to_string(t.size() - 2) + " values" +
            c.count_hint);
  auto curve = std::make_shared<SootLambdaCurve>();
  for (int k = 0; k < n; ++k) {
    curve->lambda.push_back(ps.number(t[2 + k], key + " " + c.x_name + " " + std::to_string(k)));
    if (c.x_positive && !(curve->lambda[k] > 0))
      ps.fail(key + " " + c.x_name + " " + std::to_string(k) + " must be positive");
    if (k > 0 && !(curve->lambda[k] > curve->lambda[k - 1]))
      ps.fail(key + " " + c.not_increasing + " at knot " + std::to_string(k));
  }
  for (int k = 0; k < n; ++k)
    curve->soot_pct.push_back(ps.number(t[2 + n + k], key + " " + c.y_name + " " + std::to_string(k)));
  return curve;
}

}  // namespace

void write_lpv_table(std::ostream& out, const LpvTable& table_in) {
  table_in.validate();
  LpvTable table = table_in;
  table.update_spectral_radii();
  const bool lambda_term = table.soot_lambda != nullptr;
  out << kMagic << ' ' << (lambda_term ? 3 : 2) << '\n';
  out << "# LPV emissions and airpath models of dieselmpc (format: docs/hierarchicalmpc.md).\n";
  out << "# emissions: x = (NOx ppm, soot %) as emissions_state maps them, u = (p_im kPa, chi_egr %, w_inj mg/stroke),"
         " normalised;\n";
  out << "# airpath: z = (p_im kPa, chi_egr %), v = (u_egr %, u_vgt % open), w_ss = w_inj of the point.\n";
  std::string command = table.command;
  for (char& c : command)
    if (c == '\n' || c == '\r') c = ' ';
  out << "command " << (command.empty() ? "(unknown)" : command) << '\n';
  out << "emissions_state";
  const EmissionsStateMap& map = table.emissions_state();
  for (int i = 0; i < 2; ++i) {
    out << ' ' << kStateNames[i];
    if (map.is_log(i))
      out << " log " << text::shortest(map.log_offset[i]);
    else
      out << " linear";
  }
  out << '\n';
  auto write_curve = [&out](const char* key, const SootLambdaCurve& c) {
    out << key << ' ' << c.lambda.size();
    for (double v : c.lambda) out << ' ' << text::shortest(v);
    for (double v : c.soot_pct) out << ' ' << text::shortest(v);
    out << '\n';
  };
  if (lambda_term) {
    out << "# soot lambda curve: knots, then lambda_O [1] and soot [%] at each (docs/identify.md)\n";
    write_curve("soot_lambda_curve", *table.soot_lambda);
  }
  if (lambda_term && table.nox_egr) {
    out << "# NOx EGR curve: knots, then the EGR rate's deviation from the point's [%-points] and NOx / NOx_ss at each\n";
    write_curve("nox_egr_curve", *table.nox_egr);
  }
  out << "sample_time_emissions_s " << text::shortest(table.sample_time_emissions_s) << '\n';
  out << "sample_time_airpath_s " << text::shortest(table.sample_time_airpath_s) << '\n';
  out << "grid N_e_rpm " << table.num_speeds();
  for (double v : table.speeds_rpm()) out << ' ' << text::shortest(v);
  out << "\ngrid w_inj_mg " << table.num_fuels();
  for (double v : table.fuels_mg()) out << ' ' << text::shortest(v);
  out << '\n';
  // A readable summary of the fits (comments: the point blocks below are what is read).
  out << "# fit summary: i j N_e_rpm w_inj_mg | emissions: spectral radius, RMS NOx, RMS soot (normalised) |"
         " airpath: spectral radius, RMS p_im kPa, RMS chi_egr %\n";
  for (int i = 0; i < table.num_speeds(); ++i)
    for (int j = 0; j < table.num_fuels(); ++j) {
      const LpvFitReport& f = table.point(i, j).fit;
      char line[256];
      std::snprintf(line, sizeof line, "#   %d %d %g %g | %.4f %.4g %.4g | %.4f %.4g %.4g%s\n", i, j,
                    table.speeds_rpm()[i], table.fuels_mg()[j], f.emissions_spectral_radius, f.emissions_rms[0],
                    f.emissions_rms[1], f.airpath_spectral_radius, f.airpath_rms[0], f.airpath_rms[1],
                    f.emissions_spectral_radius >= 1.0 || f.airpath_spectral_radius >= 1.0 ? "  UNSTABLE" : "");
      out << line;
    }
  for (int i = 0; i < table.num_speeds(); ++i)
    for (int j = 0; j < table.num_fuels(); ++j) {
      const LpvPoint& p = table.point(i, j);
      out << "point " << i << ' ' << j << " N_e_rpm " << text::shortest(table.speeds_rpm()[i]) << " w_inj_mg "
          << text::shortest(table.fuels_mg()[j]) << '\n';
      out << "  emissions.A";               put_row_major(out, p.emissions.A);                  out << '\n';
      out << "  emissions.B";               put_row_major(out, p.emissions.B);                  out << '\n';
      out << "  emissions.x_ss";            put_row_major(out, p.emissions.x_ss.transpose());   out << '\n';
      out << "  emissions.sigma_x";         put_row_major(out, p.emissions.sigma_x.transpose()); out << '\n';
      out << "  emissions.u_ss";            put_row_major(out, p.emissions.u_ss.transpose());   out << '\n';
      out << "  emissions.sigma_u";         put_row_major(out, p.emissions.sigma_u.transpose()); out << '\n';
      out << "  emissions.fit_rms";         put_row_major(out, p.fit.emissions_rms.transpose()); out << '\n';
      out << "  emissions.spectral_radius " << text::shortest(p.fit.emissions_spectral_radius) << '\n';
      if (lambda_term) out << "  emissions.lambda_ss " << text::shortest(p.emissions.lambda_ss) << '\n';
      out << "  airpath.A";                 put_row_major(out, p.airpath.A);                    out << '\n';
      out << "  airpath.B";                 put_row_major(out, p.airpath.B);                    out << '\n';
      out << "  airpath.B_f";               put_row_major(out, p.airpath.B_f.transpose());      out << '\n';
      out << "  airpath.z_ss";              put_row_major(out, p.airpath.z_ss.transpose());     out << '\n';
      out << "  airpath.v_ss";              put_row_major(out, p.airpath.v_ss.transpose());     out << '\n';
      out << "  airpath.fit_rms";           put_row_major(out, p.fit.airpath_rms.transpose());  out << '\n';
      out << "  airpath.spectral_radius " << text::shortest(p.fit.airpath_spectral_radius) << '\n';
      out << "end\n";
    }
  if (!out) throw LpvError("LPV table: write failed");
}

void write_lpv_table_file(const std::string& path, const LpvTable& table) {
  std::ofstream out(path);
  if (!out) throw LpvError(path + ": cannot open for writing");
  write_lpv_table(out, table);
  out.close();
  if (!out) throw LpvError(path + ": write failed");
}

LpvTable read_lpv_table(std::istream& in, const std::string& name) {
  Parser ps(in, name);
  std::vector<std::string> t;
  if (!ps.next(t)) ps.fail("empty file: expected '" + std::string(kMagic) + " " + std::to_string(kVersion) + "'");
  if (t.size() != 2 || t[0] != kMagic) ps.fail("not an LPV table: expected '" + std::string(kMagic) + " <version>'");
  const int version = ps.integer(t[1], "format version");
  if (version < kOldestVersion || version > kVersion)
    ps.fail("unsupported format version " + t[1] + " (this reader knows " + std::to_string(kOldestVersion) + " to " +
            std::to_string(kVersion) + ")");
  EmissionsStateMap state_map;  // version 1: linear states
  bool have_state_map = false;
  std::shared_ptr<const SootLambdaCurve> curve, nox_curve;  // version 3 (nox_curve optional)

  std::string command;
  double ts_e = -1, ts_a = -1;
  std::vector<double> axes[2];
  bool have_axis[2] = {false, false};
  // Header until the first point.
  bool in_points = false;
  while (!in_points) {
    if (!ps.next(t)) ps.fail("unexpected end of file in the header (no points)");
    const std::string& key = t[0];
    if (key == "command") {
      for (std::size_t k = 1; k < t.size(); ++k) command += (k > 1 ? " " : "") + t[k];
    } else if (key == "sample_time_emissions_s" || key == "sample_time_airpath_s") {
      if (t.size() != 2) ps.fail(key + " needs one value");
      const double v = ps.number(t[1], key);
      if (!(v > 0)) ps.fail(key + " must be positive, got " + t[1]);
      (key == "sample_time_emissions_s" ? ts_e : ts_a) = v;
    } else if (key == "emissions_state") {
      if (version < 2) ps.fail("emissions_state is a format 2 key (this file says format " + std::to_string(version) + ")");
      if (have_state_map) ps.fail("emissions_state given twice");
      // emissions_state NOx <linear | log OFFSET> soot <linear | log OFFSET>
      std::size_t k = 1;
      for (int i = 0; i < 2; ++i) {
        const std::string expected = kStateNames[i];
        if (k >= t.size() || t[k] != expected)
          ps.fail("emissions_state: expected '" + expected + "' at value " + std::to_string(k) +
                  " (emissions_state NOx <linear | log OFFSET> soot <linear | log OFFSET>)");
        ++k;
        if (k < t.size() && t[k] == "linear") {
          ++k;
        } else if (k < t.size() && t[k] == "log") {
          if (++k >= t.size()) ps.fail("emissions_state: " + expected + " log needs its offset");
          const double off = ps.number(t[k], "emissions_state " + expected + " log offset");
          if (!(off > 0)) ps.fail("emissions_state: " + expected + " log offset must be positive, got " + t[k]);
          state_map.log_offset[i] = off;
          ++k;
        } else {
          ps.fail("emissions_state: " + expected + " must be 'linear' or 'log OFFSET'");
        }
      }
      if (k != t.size()) ps.fail("emissions_state: unexpected '" + t[k] + "' after the soot state");
      have_state_map = true;
    } else if (key == "soot_lambda_curve") {
      curve = read_curve(ps, t, version, curve != nullptr,
                         {"soot_lambda_curve", "lambda", "soot", "the lambda values and the soot values",
                          " (expected twice the count: lambda values, then soot values)", "lambda is not strictly increasing",
                          true});
    } else if (key == "nox_egr_curve") {
      nox_curve = read_curve(ps, t, version, nox_curve != nullptr,
                             {"nox_egr_curve", "deviation", "ratio", "the EGR-rate deviations and the NOx ratios",
                              " (expected twice the count)", "deviation is not strictly increasing", false});
    } else if (key == "grid") {
      if (t.size() < 3) ps.fail("grid needs a name, a count and the values");
      const int a = t[1] == "N_e_rpm" ? 0 : t[1] == "w_inj_mg" ? 1 : -1;
      if (a < 0) ps.fail("unknown grid axis '" + t[1] + "' (expected N_e_rpm or w_inj_mg)");
      if (have_axis[a]) ps.fail("grid axis " + t[1] + " given twice");
      const int n = ps.integer(t[2], "grid count");
      if (n < 1 || static_cast<std::size_t>(n) + 3 != t.size())
        ps.fail("grid " + t[1] + " declares " + t[2] + " values but lists " + std::to_string(t.size() - 3));
      for (int k = 0; k < n; ++k) {
        axes[a].push_back(ps.number(t[3 + k], "grid " + t[1] + " value " + std::to_string(k)));
        if (k > 0 && !(axes[a][k] > axes[a][k - 1])) ps.fail("grid " + t[1] + " is not strictly increasing at value " + std::to_string(k));
      }
      have_axis[a] = true;
    } else if (key == "point") {
      in_points = true;
    } else {
      ps.fail("unknown header key '" + key + "'");
    }
  }
  if (!have_axis[0] || !have_axis[1]) ps.fail("point before both grid axes (N_e_rpm, w_inj_mg) were given");
  if (ts_e < 0) ps.fail("header lacks sample_time_emissions_s");
  if (ts_a < 0) ps.fail("header lacks sample_time_airpath_s");
  if (version >= 2 && !have_state_map) ps.fail("header lacks emissions_state (required from format 2)");
  if (version >= 3 && !curve) ps.fail("header lacks soot_lambda_curve (required in format 3)");
  if (curve && !state_map.linear()) ps.fail("soot_lambda_curve needs a linear emissions_state (the term adds % soot)");

  LpvTable table(axes[0], axes[1]);
  table.command = command;
  table.sample_time_emissions_s = ts_e;
  table.sample_time_airpath_s = ts_a;
  table.soot_lambda = curve;
  table.nox_egr = nox_curve;
  std::vector<char> seen(static_cast<std::size_t>(table.num_speeds() * table.num_fuels()), 0);
  int points_read = 0;
  // t holds a "point" line here.
  for (;;) {
    if (t.size() != 7 || t[0] != "point" || t[3] != "N_e_rpm" || t[5] != "w_inj_mg")
      ps.fail("expected 'point <i> <j> N_e_rpm <value> w_inj_mg <value>'");
    const int i = ps.integer(t[1], "point speed index"), j = ps.integer(t[2], "point fuel index");
    if (i < 0 || i >= table.num_speeds() || j < 0 || j >= table.num_fuels())
      ps.fail("point (" + t[1] + ", " + t[2] + ") outside the " + std::to_string(table.num_speeds()) + " x " +
              std::to_string(table.num_fuels()) + " grid");
    if (seen[i * table.num_fuels() + j]) ps.fail("point (" + t[1] + ", " + t[2] + ") given twice");
    seen[i * table.num_fuels() + j] = 1;
    const double ne = ps.number(t[4], "N_e_rpm"), wi = ps.number(t[6], "w_inj_mg");
    auto near = [](double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(b)); };
    if (!near(ne, table.speeds_rpm()[i]) || !near(wi, table.fuels_mg()[j]))
      ps.fail("point (" + t[1] + ", " + t[2] + ") coordinates do not match the grid");
    const int point_line = ps.line();
    LpvPoint& p = table.point(i, j);
    std::map<std::string, std::vector<double>> values;
    for (;;) {
      if (!ps.next(t)) ps.fail("unexpected end of file inside point (" + std::to_string(i) + ", " + std::to_string(j) + "): missing 'end'");
      if (t[0] == "end") {
        if (t.size() != 1) ps.fail("'end' takes no values");
        break;
      }
      const Entry* e = nullptr;
      for (const Entry& k : kEntries)
        if (t[0] == k.key) e = &k;
      if (t[0] == kLambdaEntry.key) {
        if (version < 3) ps.fail("emissions.lambda_ss is a format 3 entry (this file says format " + std::to_string(version) + ")");
        e = &kLambdaEntry;
      }
      if (!e) ps.fail("unknown point entry '" + t[0] + "'");
      if (values.count(t[0])) ps.fail("entry " + t[0] + " given twice in this point");
      if (static_cast<int>(t.size()) - 1 != e->count)
        ps.fail(t[0] + " needs " + std::to_string(e->count) + " values, got " + std::to_string(t.size() - 1));
      std::vector<double> v;
      for (std::size_t k = 1; k < t.size(); ++k) v.push_back(ps.number(t[k], t[0] + " value " + std::to_string(k)));
      values[t[0]] = std::move(v);
    }
    for (const Entry& k : kEntries)
      if (!values.count(k.key))
        ps.fail("point (" + std::to_string(i) + ", " + std::to_string(j) + ") from line " + std::to_string(point_line) +
                " lacks " + k.key);
    if (version >= 3) {
      if (!values.count(kLambdaEntry.key))
        ps.fail("point (" + std::to_string(i) + ", " + std::to_string(j) + ") from line " + std::to_string(point_line) +
                " lacks " + kLambdaEntry.key + " (required in format 3)");
      p.emissions.lambda_ss = values[kLambdaEntry.key][0];
    }
    get_row_major(p.emissions.A, values["emissions.A"]);
    get_row_major(p.emissions.B, values["emissions.B"]);
    p.emissions.x_ss = Eigen::Map<Eigen::Vector2d>(values["emissions.x_ss"].data());
    p.emissions.sigma_x = Eigen::Map<Eigen::Vector2d>(values["emissions.sigma_x"].data());
    p.emissions.u_ss = Eigen::Map<Eigen::Vector3d>(values["emissions.u_ss"].data());
    p.emissions.sigma_u = Eigen::Map<Eigen::Vector3d>(values["emissions.sigma_u"].data());
    p.fit.emissions_rms = Eigen::Map<Eigen::Vector2d>(values["emissions.fit_rms"].data());
    p.fit.emissions_spectral_radius = values["emissions.spectral_radius"][0];
    p.emissions.state = state_map;
    get_row_major(p.airpath.A, values["airpath.A"]);
    get_row_major(p.airpath.B, values["airpath.B"]);
    p.airpath.B_f = Eigen::Map<Eigen::Vector2d>(values["airpath.B_f"].data());
    p.airpath.z_ss = Eigen::Map<Eigen::Vector2d>(values["airpath.z_ss"].data());
    p.airpath.v_ss = Eigen::Map<Eigen::Vector2d>(values["airpath.v_ss"].data());
    p.fit.airpath_rms = Eigen::Map<Eigen::Vector2d>(values["airpath.fit_rms"].data());
    p.fit.airpath_spectral_radius = values["airpath.spectral_radius"][0];
    if ((p.emissions.sigma_x.array() <= 0).any() || (p.emissions.sigma_u.array() <= 0).any())
      ps.fail("point (" + std::to_string(i) + ", " + std::to_string(j) + "): sigma_x and sigma_u must be positive");
    // The stated spectral radius is a checksum of the matrices: a hand-edited or truncated A is caught here.
    auto check_radius = [&](double stated, const Eigen::Matrix2d& A, const char* what) {
      const double actual = spectral_radius(A);
      if (std::abs(stated - actual) > 1e-9 + 1e-7 * actual)
        ps.fail(std::string("point (") + std::to_string(i) + ", " + std::to_string(j) + "): " + what +
                " spectral radius " + text::shortest(stated) + " does not match its matrix (" + text::shortest(actual) + ")");
    };
    check_radius(p.fit.emissions_spectral_radius, p.emissions.A, "emissions.A");
    check_radius(p.fit.airpath_spectral_radius, p.airpath.A, "airpath.A");
    ++points_read;
    if (!ps.next(t)) break;
  }
  if (points_read != table.num_speeds() * table.num_fuels()) {
    for (int i = 0; i < table.num_speeds(); ++i)
      for (int j = 0; j < table.num_fuels(); ++j)
        if (!seen[i * table.num_fuels() + j])
          ps.fail("end of file: point (" + std::to_string(i) + ", " + std::to_string(j) + ") missing (" +
                  std::to_string(points_read) + " of " + std::to_string(table.num_speeds() * table.num_fuels()) +
                  " points given)");
  }
  if (version >= 3) {  // the λ term's entries against each other (lambda_ss above the point's EGR fraction)
    try {
      table.validate();
    } catch (const LpvError& e) {
      throw LpvError(name + ": " + e.what());
    }
  }
  return table;
}

LpvTable read_lpv_table_file(const std::string& path) {
  // A bounded read: `lpv_file` is an FMU parameter, and /dev/zero or a folder must fail with a message.
  // The shipped tables are a few hundred kB; 64 MB is far beyond any identification grid.
  std::istringstream in(text::read_bounded<LpvError>(path, 64u << 20, "LPV table file"));
  return read_lpv_table(in, path);
}

}  // namespace dieselmpc::hierarchicalmpc
