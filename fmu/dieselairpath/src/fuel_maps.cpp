#include "dieselmpc/airpath/fuel_maps.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

#include "dieselmpc/airpath/errors.hpp"
#include "resource_text.hpp"
#include "dieselmpc/text/bounded_read.hpp"

namespace dieselmpc::airpath {
namespace {

using detail::fail;
using detail::trim;

// Index i and weight so that v ~ axis[i]*(1-w) + axis[i+1]*w, clamped to the axis.
void locate(const std::vector<double>& axis, double v, std::size_t& i, double& w) {
  if (axis.size() == 1 || v <= axis.front()) {
    i = 0;
    w = 0;
    return;
  }
  if (v >= axis.back()) {
    i = axis.size() - 2;
    w = 1;
    return;
  }
  i = static_cast<std::size_t>(std::upper_bound(axis.begin(), axis.end(), v) - axis.begin()) - 1;
  w = (v - axis[i]) / (axis[i + 1] - axis[i]);
}

}  // namespace

FuelSystemMaps FuelSystemMaps::parse(const std::string& text, const std::string& source, double rho) {
  if (!(rho > 0) || !std::isfinite(rho)) fail(source, 0, "fuel density must be positive");
  static const char* kHeader = "N_e_rpm,w_inj_mg,p_rail_MPa,soi_main_degBTDC,q_pilot_mm3";
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  bool header_seen = false;
  struct Row {
    double v[5];
    int line;
  };
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    ++line_no;
    line = trim(line);
    if (line.empty() || line[0] == '#') continue;
    if (!header_seen) {
      if (line != kHeader) fail(source, line_no, std::string("expected the column header '") + kHeader + "'");
      header_seen = true;
      continue;
    }
    Row r{{}, line_no};
    std::istringstream ls(line);
    std::string cell;
    int col = 0;
    while (std::getline(ls, cell, ',')) {
      if (col >= 5) fail(source, line_no, "more than 5 columns");
      cell = trim(cell);
      char* end = nullptr;
      const double v = std::strtod(cell.c_str(), &end);
      if (cell.empty() || *end != '\0') fail(source, line_no, "column " + std::to_string(col + 1) + ": '" + cell + "' is not a number");
      if (!std::isfinite(v)) fail(source, line_no, "column " + std::to_string(col + 1) + " is not finite");
      r.v[col++] = v;
    }
    if (col != 5) fail(source, line_no, "expected 5 columns, found " + std::to_string(col));
    if (r.v[2] <= 0) fail(source, line_no, "rail pressure must be positive");
    if (r.v[4] < 0) fail(source, line_no, "pilot quantity must not be negative");
    if (r.v[4] * rho * 1e-3 > r.v[1]) fail(source, line_no, "pilot quantity exceeds the total fuel quantity");
    rows.push_back(r);
  }
  if (!header_seen) fail(source, 0, "no column header found");
  if (rows.empty()) fail(source, 0, "no data rows");
  FuelSystemMaps m;
  m.rho_ = rho;
  for (const Row& r : rows) {
    if (m.speeds_.empty() || r.v[0] != m.speeds_.back()) {
      if (!m.speeds_.empty() && r.v[0] <= m.speeds_.back())
        fail(source, r.line, "N_e_rpm must be ascending (rows sorted by speed, then fuel)");
      m.speeds_.push_back(r.v[0]);
    }
  }
  const std::size_t nf = rows.size() / m.speeds_.size();
  if (nf * m.speeds_.size() != rows.size()) fail(source, 0, "the table is not a full rectangular grid");
  for (std::size_t k = 0; k < nf; ++k) m.fuels_.push_back(rows[k].v[1]);
  for (std::size_t k = 1; k < nf; ++k)
    if (!(m.fuels_[k] > m.fuels_[k - 1])) fail(source, rows[k].line, "w_inj_mg must be ascending within a speed");
  for (std::size_t i = 0; i < m.speeds_.size(); ++i)
    for (std::size_t k = 0; k < nf; ++k) {
      const Row& r = rows[i * nf + k];
      if (r.v[0] != m.speeds_[i] || r.v[1] != m.fuels_[k])
        fail(source, r.line, "the table is not a full rectangular grid (expected N_e_rpm " + std::to_string(m.speeds_[i]) +
                                 ", w_inj_mg " + std::to_string(m.fuels_[k]) + ")");
      m.p_rail_.push_back(r.v[2]);
      m.soi_.push_back(r.v[3]);
      m.q_pilot_.push_back(r.v[4]);
    }
  return m;
}

FuelSystemMaps FuelSystemMaps::load(const std::string& path, double rho) {
  // The shipped map is a few kB; 64 MB leaves room for far finer grids.
  return parse(text::read_bounded<ResourceFileError>(path, 64u << 20, "fuel-system map file"), path, rho);
}

FuelSystemCommand FuelSystemMaps::evaluate(double N_e_rpm, double w_inj_mg, double dn_t_dt_rpm_s) const {
  if (!std::isfinite(N_e_rpm) || !std::isfinite(w_inj_mg) || !std::isfinite(dn_t_dt_rpm_s))
    throw InvalidInputError("fuel-system maps: non-finite input (N_e_rpm, w_inj_mg or dn_t_dt_rpm_s)");
  std::size_t i = 0, k = 0;
  double wi = 0, wk = 0;
  locate(speeds_, N_e_rpm, i, wi);
  locate(fuels_, w_inj_mg, k, wk);
  const std::size_t nf = fuels_.size();
  const std::size_t i1 = speeds_.size() > 1 ? i + 1 : i, k1 = nf > 1 ? k + 1 : k;
  auto interp = [&](const std::vector<double>& t) {
    return (1 - wi) * ((1 - wk) * t[i * nf + k] + wk * t[i * nf + k1]) + wi * ((1 - wk) * t[i1 * nf + k] + wk * t[i1 * nf + k1]);
  };
  FuelSystemCommand c;
  c.p_rail_MPa = interp(p_rail_);
  c.soi_main_degBTDC = interp(soi_);
  const double q_total = 1e3 * std::max(w_inj_mg, 0.0) / rho_;
  const double tip_in_mm3 = std::min(kPilotGain_mm3_per_rpm_s * std::max(dn_t_dt_rpm_s, 0.0), kPilotBoostMax_mm3);
  c.q_pilot_mm3 = std::min(interp(q_pilot_) + tip_in_mm3, q_total);
  c.q_main_mm3 = q_total - c.q_pilot_mm3;
  return c;
}

}  // namespace dieselmpc::airpath
