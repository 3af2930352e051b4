#include "dieselmpc/observers/kpi.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "dieselmpc/kpi/kpi.hpp"

namespace dieselmpc::master {

KpiObserver::KpiObserver(std::vector<std::string> signals, double from_s)
    : names_(std::move(signals)), from_s_(from_s), series_(names_) {}

void KpiObserver::started(const Execution& exe) {
  kpis_.clear();
  for (const auto& n : names_)
    if (!exe.find_signal(n))
      throw SimulationError("KPI signal '" + n + "' is not a signal of the execution (register it with add_kpis)");
  series_.started(exe);
}

void KpiObserver::stepped(const Execution& exe) { series_.stepped(exe); }
void KpiObserver::finished(const Execution& exe, const RunSummary& summary) {
  series_.finished(exe, summary);
  evaluate();
}
void KpiObserver::failed(const Execution& exe, const std::string& message) {
  series_.failed(exe, message);
  evaluate();
}

void KpiObserver::evaluate() {
  kpis_.clear();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const csv::Table& table = series_.table();
  if (table.data.empty()) return;  // failed before the start
  const std::vector<double>& t_ = table.data[0];
  for (std::size_t k = 0; k + 1 < table.cols(); ++k) {
    Kpi p;
    p.signal = names_[k];
    p.unit = table.units[k + 1];
    const auto& v = table.data[k + 1];
    if (v.empty()) {
      kpis_.push_back(p);
      continue;
    }
    p.final = v.back();
    const kpi::Window w{from_s_, std::numeric_limits<double>::infinity()};
    for (std::size_t i = 0; i < v.size(); ++i)
      if (t_[i] >= from_s_) {
        ++p.samples;
        if (!std::isfinite(v[i])) p.finite = false;
      }
    if (!p.finite) {
      p.integral = p.mean = p.min = p.max = p.t_min = p.t_max = nan;
    } else if (t_.back() <= std::max(from_s_, t_.front())) {  // a single point: nothing to integrate
      p.min = p.max = p.mean = v.back();
      p.t_min = p.t_max = t_.back();
    } else {
      const kpi::Signal s{t_, v, p.signal};
      p.integral = kpi::integral(s, w);
      p.mean = kpi::time_average(s, w);
      const kpi::Peak hi = kpi::peak(s, w), lo = kpi::trough(s, w);
      p.max = hi.value;
      p.t_max = hi.t_s;
      p.min = lo.value;
      p.t_min = lo.t_s;
    }
    kpis_.push_back(p);
  }
}

const Kpi& KpiObserver::kpi(const std::string& signal) const {
  for (const auto& k : kpis_)
    if (k.signal == signal) return k;
  throw SimulationError("no KPI for signal '" + signal + "'");
}

std::shared_ptr<KpiObserver> add_kpis(Execution& exe, const std::vector<std::string>& signals, double from_s) {
  for (const auto& s : signals)
    if (!exe.find_signal(s)) exe.add_signal(s);
  auto k = std::make_shared<KpiObserver>(signals, from_s);
  exe.add_observer(k);
  return k;
}

std::string format_kpis(const std::vector<Kpi>& kpis) {
  std::ostringstream os;
  os.precision(6);
  for (const auto& k : kpis) {
    const std::string u = k.unit.empty() ? "" : " " + k.unit;
    os << k.signal << (k.unit.empty() ? "" : " [" + k.unit + "]") << ": integral " << k.integral << u
       << (k.unit.empty() ? " s" : ".s") << ", mean " << k.mean << ", min " << k.min << " at " << k.t_min << " s, max "
       << k.max << " at " << k.t_max << " s, final " << k.final << (k.finite ? "" : " (non-finite samples)") << "\n";
  }
  return os.str();
}

}  // namespace dieselmpc::master
