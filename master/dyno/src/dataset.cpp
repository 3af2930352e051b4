#include "dieselmpc/dyno/dataset.hpp"
#include "dieselmpc/signals/signals.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

namespace dieselmpc::dyno {

const std::vector<std::string>& table1_candidates() {
  static const std::vector<std::string> v{signals::p_rail, signals::soi_main, signals::q_main, signals::q_pilot, signals::M_e, signals::N_e,
                                          signals::p_im,   signals::p_em,     signals::maf,    signals::u_egr,   signals::u_vgt};
  return v;
}

std::vector<ExportColumn> export_columns(const SensorSettings& s) {
  std::vector<ExportColumn> cols;
  const std::size_t nc = s.channels.size();
  const auto& t1 = table1_candidates();
  auto is_t1 = [&](const std::string& n) { return std::find(t1.begin(), t1.end(), n) != t1.end(); };
  for (const auto& name : t1)
    for (std::size_t i = 0; i < nc; ++i)
      if (s.channels[i].column == name) cols.push_back({name, s.channels[i].unit, i, i});
  cols.push_back({signals::NOx, "ppm", nc, nc});
  cols.push_back({signals::soot, "%", nc + 1, nc + 2});
  for (std::size_t i = 0; i < nc; ++i)
    if (!is_t1(s.channels[i].column)) cols.push_back({s.channels[i].column, s.channels[i].unit, i, i});
  cols.push_back({"soot_mg_m3", "mg/m3", nc + 2, nc + 1});
  return cols;
}

namespace {
std::vector<std::string> comments(const FileHeader& h) { return h.lines; }
}  // namespace

void write_steady_state(const std::filesystem::path& file, const SteadyOutcome& out, const SensorSettings& s,
                        const FileHeader& header, bool truth) {
  const auto cols = export_columns(s);
  std::vector<std::string> names{"point"}, units{"1"};
  for (const auto& c : cols) {
    names.push_back(c.name);
    units.push_back(c.unit);
  }
  const std::size_t nox = s.channels.size(), soot = nox + 1;
  if (!truth) {
    for (const auto& [n, u] : std::vector<std::pair<std::string, std::string>>{
             {"NOx_sd", "ppm"}, {"soot_sd", "%"}, {"t_settle", "s"}, {"stability", "1"}, {"site", "1"}, {"move", "1"}}) {
      names.push_back(n);
      units.push_back(u);
    }
  }
  csv::Writer w(file, names, units, comments(header));
  w.set_significant_digits(8);  // beyond every instrument's resolution; keeps the file readable
  std::vector<double> row;
  for (const auto& r : out.results) {
    row.clear();
    row.push_back(static_cast<double>(r.point.index));
    for (const auto& c : cols) row.push_back(truth ? r.clean_mean[c.reading] : r.mean[c.reading]);
    if (!truth) {
      row.push_back(r.sd[nox]);
      row.push_back(r.sd[soot]);
      row.push_back(r.settle_s);
      row.push_back(r.stability);
      row.push_back(static_cast<double>(r.point.site));
      row.push_back(static_cast<double>(r.point.move));
    }
    w.write_row(row);
  }
  w.flush();
}

void write_failures(const std::filesystem::path& file, const SteadyOutcome& out, const FileHeader& header) {
  std::ofstream f(file);
  if (!f) throw std::runtime_error(file.string() + ": cannot write");
  for (const auto& l : header.lines) f << "# " << l << "\n";
  f << "# " << out.failures.size() << " steady-state point(s) failed; the dataset holds the others\n";
  for (const auto& x : out.failures) f << x.message << "\n";
}

TransientWriter::TransientWriter(const std::filesystem::path& file, const SensorSettings& s, const FileHeader& header,
                                 bool truth)
    : cols_(export_columns(s)), truth_(truth) {
  std::vector<std::string> names{"time"}, units{"s"};
  for (const auto& c : cols_) {
    names.push_back(c.name);
    units.push_back(c.unit);
  }
  w_ = std::make_unique<csv::Writer>(file, names, units, comments(header));
  w_->set_flush_interval(0.2);
  w_->set_significant_digits(8);
  row_.resize(names.size());
}

void TransientWriter::write(const TransientSample& x) {
  row_[0] = std::round(x.t_s * 1e6) / 1e6;  // n * 0.01 s printed as the decimal it means
  for (std::size_t i = 0; i < cols_.size(); ++i)
    row_[i + 1] = truth_ ? x.raw[cols_[i].raw] : x.reading.measured[cols_[i].reading];
  w_->write_row(row_);
  ++rows_;
}

}  // namespace dieselmpc::dyno
