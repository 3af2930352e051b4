// KPI accumulators over a run: per signal, the time integral (trapezoidal over the communication
// points), mean (integral / duration), minimum and maximum with their times, and the final value.
// E.g. cumulative NOx = integral of a NOx mass flow; peak soot = max.
#pragma once

#include <string>
#include <vector>

#include "algorithm/execution.hpp"

namespace dieselmpc::master {

struct Kpi {
  std::string signal, unit;
  double integral = 0, mean = 0, min = 0, max = 0, t_min = 0, t_max = 0, final = 0;
  std::size_t samples = 0;
  bool finite = true;  // false when a sample was NaN/inf (then integral/mean are NaN)
};

class KpiObserver : public Observer {
public:
  // signals: names as in Execution::signals(); use add_kpis() to also register non-outputs.
  explicit KpiObserver(std::vector<std::string> signals);
  void started(const Execution& exe) override;
  void stepped(const Execution& exe) override;
  const std::vector<Kpi>& kpis() const { return kpis_; }
  const Kpi& kpi(const std::string& signal) const;

private:
  void sample(const Execution& exe);
  std::vector<std::string> names_;
  std::vector<std::size_t> index_;
  std::vector<Kpi> kpis_;
  std::vector<double> last_;
  double t0_ = 0, last_t_ = 0;
};

std::shared_ptr<KpiObserver> add_kpis(Execution& exe, const std::vector<std::string>& signals);
// One line per KPI: "NOx [ppm]: integral 1.2e3 ppm.s, mean 300, min 250 at 0 s, max 700 at 1.4 s, final 650"
std::string format_kpis(const std::vector<Kpi>& kpis);

}  // namespace dieselmpc::master
