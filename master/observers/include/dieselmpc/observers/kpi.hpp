// KPIs of a run (`simulate --kpi`): per signal the time integral, mean (integral / duration), minimum
// and maximum with their times, and the final value — computed with master/kpi (the study's one KPI
// library: trapezoidal rule, piecewise-linear peaks, a window that can skip a warm-up) on the samples
// collected at every communication point (by a SeriesRecorder, as paper and sweep collect theirs). E.g. cumulative NOx = integral of NOx; peak soot = max.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/observers/series_recorder.hpp"

namespace dieselmpc::master {

struct Kpi {
  std::string signal, unit;
  double integral = 0, mean = 0, min = 0, max = 0, t_min = 0, t_max = 0, final = 0;
  std::size_t samples = 0;  // samples inside the window
  bool finite = true;       // false when a sample was NaN/inf (then integral, mean, min, max are NaN)
};

class KpiObserver : public Observer {
public:
  // signals: names as in Execution::signals(); use add_kpis() to also register non-outputs.
  // from_s: the KPIs cover [from_s, end of run] (e.g. after a warm-up); default the whole run.
  explicit KpiObserver(std::vector<std::string> signals, double from_s = -std::numeric_limits<double>::infinity());
  void started(const Execution& exe) override;
  void stepped(const Execution& exe) override;
  void finished(const Execution& exe, const RunSummary&) override;
  void failed(const Execution& exe, const std::string&) override;
  // Valid after the run finished or failed (up to the failure).
  const std::vector<Kpi>& kpis() const { return kpis_; }
  const Kpi& kpi(const std::string& signal) const;

private:
  void evaluate();
  std::vector<std::string> names_;
  double from_s_;
  SeriesRecorder series_;  // every communication point, exact values
  std::vector<Kpi> kpis_;
};

std::shared_ptr<KpiObserver> add_kpis(Execution& exe, const std::vector<std::string>& signals,
                                      double from_s = -std::numeric_limits<double>::infinity());
// One line per KPI: "NOx [ppm]: integral 1.2e3 ppm.s, mean 300, min 250 at 0 s, max 700 at 1.4 s, final 650"
std::string format_kpis(const std::vector<Kpi>& kpis);

}  // namespace dieselmpc::master
