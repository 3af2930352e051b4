#include "observers/kpi.hpp"

#include <cmath>
#include <limits>
#include <sstream>

namespace dieselmpc::master {

KpiObserver::KpiObserver(std::vector<std::string> signals) : names_(std::move(signals)) {}

void KpiObserver::started(const Execution& exe) {
  index_.clear();
  kpis_.clear();
  for (const auto& n : names_) {
    auto i = exe.find_signal(n);
    if (!i) throw SimulationError("KPI signal '" + n + "' is not a signal of the execution (register it with add_kpis)");
    index_.push_back(*i);
    Kpi k;
    k.signal = n;
    k.unit = exe.signals()[*i].unit;
    k.min = std::numeric_limits<double>::infinity();
    k.max = -std::numeric_limits<double>::infinity();
    kpis_.push_back(k);
  }
  last_.assign(index_.size(), 0.0);
  t0_ = last_t_ = exe.time();
  sample(exe);
}

void KpiObserver::stepped(const Execution& exe) { sample(exe); }

void KpiObserver::sample(const Execution& exe) {
  const double t = exe.time();
  for (std::size_t k = 0; k < index_.size(); ++k) {
    Kpi& p = kpis_[k];
    const double x = exe.value(index_[k]);
    if (!std::isfinite(x)) p.finite = false;
    if (p.samples > 0) p.integral += 0.5 * (x + last_[k]) * (t - last_t_);
    if (x < p.min) { p.min = x; p.t_min = t; }
    if (x > p.max) { p.max = x; p.t_max = t; }
    p.final = x;
    ++p.samples;
    p.mean = t > t0_ ? p.integral / (t - t0_) : x;
    last_[k] = x;
  }
  last_t_ = t;
}

const Kpi& KpiObserver::kpi(const std::string& signal) const {
  for (const auto& k : kpis_)
    if (k.signal == signal) return k;
  throw SimulationError("no KPI for signal '" + signal + "'");
}

std::shared_ptr<KpiObserver> add_kpis(Execution& exe, const std::vector<std::string>& signals) {
  for (const auto& s : signals)
    if (!exe.find_signal(s)) exe.add_signal(s);
  auto k = std::make_shared<KpiObserver>(signals);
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
