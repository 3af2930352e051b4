#include "dieselmpc/paper/tables.hpp"
#include "dieselmpc/paper/targets.hpp"
#include "table_format.hpp"
#include "dieselmpc/text/number.hpp"
#include "dieselmpc/signals/signals.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

namespace dieselmpc::study {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string run_name(Scenario s, Tuning t) { return std::string(name(s)) + " / " + std::string(name(t)); }

}  // namespace

namespace detail {

std::map<std::pair<Scenario, Tuning>, const RunResult*> index_runs(std::span<const RunResult> runs) {
  std::map<std::pair<Scenario, Tuning>, const RunResult*> by;
  for (const RunResult& r : runs)
    if (!by.emplace(std::pair{r.scenario, r.tuning}, &r).second)
      throw StudyError("study: run " + run_name(r.scenario, r.tuning) + " appears twice in the results");
  return by;
}

// About four significant digits, fixed notation (KPIs span 0.01 % soot to 1e6 ppm.s).
std::string fmt_value(double v) {
  if (!std::isfinite(v)) return "nan";
  const int mag = v == 0 ? 0 : static_cast<int>(std::floor(std::log10(std::abs(v))));
  return text::fixed(v, std::clamp(3 - mag, 0, 6));
}

std::string arrow(double change_pct) {
  const int d = direction(change_pct);
  return d > 0 ? "\xE2\x86\x91" : d < 0 ? "\xE2\x86\x93" : "=";  // U+2191 up, U+2193 down
}

std::string fmt_change(double change_pct) { return arrow(change_pct) + " " + text::fixed(std::abs(change_pct), 3) + "%"; }

std::string md_row(const std::vector<std::string>& cells) {
  std::string s = "|";
  for (const auto& c : cells) s += " " + c + " |";
  return s + "\n";
}

std::string md_table(const std::vector<std::string>& header, const std::vector<std::vector<std::string>>& rows) {
  std::string s = md_row(header);
  s += "|";
  for (std::size_t i = 0; i < header.size(); ++i) s += i == 0 ? " --- |" : " ---: |";
  s += "\n";
  for (const auto& r : rows) s += md_row(r);
  return s;
}

}  // namespace detail

namespace {

using detail::arrow;
using detail::fmt_change;
using detail::fmt_value;
using detail::index_runs;
using detail::md_table;

std::string fmt_paper(const PaperValue& p) { return arrow(p.change_pct) + " " + std::string(p.text) + "%"; }

double agree_value(Agreement a) {
  return a == Agreement::Agrees ? 1.0 : a == Agreement::Disagrees ? 0.0 : kNaN;
}

std::vector<const RunResult*> sorted_runs(std::span<const RunResult> runs) {
  const auto by = index_runs(runs);  // also refuses duplicates
  std::vector<const RunResult*> out;
  for (const auto& [k, r] : by) out.push_back(r);
  return out;
}

}  // namespace

double metric_value(const kpi::EmissionsKpi& k, Metric m) {
  switch (m) {
    case Metric::CumulativeNOx: return k.cumulative_NOx_ppm_s;
    case Metric::PeakNOx: return k.peak_NOx_ppm;
    case Metric::AverageSoot: return k.average_soot_pct;
    case Metric::PeakSoot: return k.peak_soot_pct;
  }
  throw StudyError("study: unknown metric");
}

int direction(double change_pct) { return change_pct > 0 ? 1 : change_pct < 0 ? -1 : 0; }

std::string_view name(Agreement a) {
  switch (a) {
    case Agreement::Reference: return "reference";
    case Agreement::Agrees: return "yes";
    case Agreement::Disagrees: return "no";
    case Agreement::NotReported: return "not reported";
    case Agreement::NoRun: return "no run";
  }
  return "?";
}

const Cell& PaperTable::at(Tuning t, Metric m, Scenario s) const {
  for (const Cell& c : cells)
    if (c.tuning == t && c.metric == m && c.scenario == s) return c;
  throw StudyError("table " + std::to_string(number) + ": no cell for " + run_name(s, t) + ", " +
                   std::string(name(m)));
}

PaperTable paper_table(int number, std::span<const RunResult> runs) {
  if (number < 2 || number > 5) throw StudyError("study: the paper has Tables 2-5, not " + std::to_string(number));
  const auto by = index_runs(runs);
  PaperTable tab;
  tab.number = number;
  const bool nox = number == 2 || number == 4;
  tab.metrics = nox ? std::vector{Metric::CumulativeNOx, Metric::PeakNOx}
                    : std::vector{Metric::AverageSoot, Metric::PeakSoot};
  const std::vector<Scenario> candidates =
      number <= 3 ? std::vector{Scenario::StepRamp} : std::vector{Scenario::Ftp, Scenario::Whtc};
  tab.caption = "Table " + std::to_string(number) + ": " + (nox ? signals::NOx : signals::soot) + " results, " +
                (number <= 3 ? "step/ramp case" : "FTP and WHTC cycles") + " (% change against w/o EMPC)";
  for (Scenario s : candidates) {
    bool any = false;
    for (Tuning t : kTunings) any = any || by.count({s, t});
    if (!any) continue;
    if (!by.count({s, Tuning::Baseline}))
      throw StudyError("table " + std::to_string(number) + ": " + std::string(name(s)) +
                       " has EMPC runs but no baseline (w/o EMPC) run to compare against");
    tab.scenarios.push_back(s);
  }
  if (tab.scenarios.empty())
    throw StudyError("table " + std::to_string(number) + ": no runs of " +
                     (number <= 3 ? std::string("the step/ramp case") : std::string("FTP or WHTC")));
  for (Tuning t : kTunings) {
    bool any = t == Tuning::Baseline;
    for (Scenario s : tab.scenarios) any = any || by.count({s, t});
    if (any) tab.tunings.push_back(t);
  }
  for (Tuning t : tab.tunings)
    for (Metric m : tab.metrics)
      for (Scenario s : tab.scenarios) {
        Cell c{s, t, m, kNaN, metric_value(by.at({s, Tuning::Baseline})->emissions, m), kNaN,
               paper_change(s, t, m), Agreement::NoRun};
        if (t == Tuning::Baseline) {
          c.value = c.baseline, c.change_pct = 0, c.agreement = Agreement::Reference;
        } else if (auto it = by.find({s, t}); it != by.end()) {
          c.value = metric_value(it->second->emissions, m);
          try {
            c.change_pct = kpi::percent_change(c.value, c.baseline);
          } catch (const std::exception& e) {
            throw StudyError("table " + std::to_string(number) + ", " + run_name(s, t) + ", " +
                             std::string(name(m)) + ": " + e.what());
          }
          c.agreement = !c.paper ? Agreement::NotReported
                        : direction(c.change_pct) == direction(c.paper->change_pct) ? Agreement::Agrees
                                                                                     : Agreement::Disagrees;
        }
        tab.cells.push_back(c);
      }
  return tab;
}

std::vector<PaperTable> paper_tables(std::span<const RunResult> runs) {
  const auto by = index_runs(runs);
  std::vector<PaperTable> out;
  for (int n = 2; n <= 5; ++n) {
    const bool has = n <= 3 ? std::any_of(std::begin(kTunings), std::end(kTunings),
                                          [&](Tuning t) { return by.count({Scenario::StepRamp, t}) > 0; })
                            : std::any_of(std::begin(kTunings), std::end(kTunings), [&](Tuning t) {
                                return by.count({Scenario::Ftp, t}) + by.count({Scenario::Whtc, t}) > 0;
                              });
    if (has) out.push_back(paper_table(n, runs));
  }
  return out;
}

std::string to_markdown(const PaperTable& tab) {
  std::vector<std::string> header{"MPC"};
  for (Metric m : tab.metrics)
    for (Scenario s : tab.scenarios) {
      const std::string col = std::string(name(m)) + (tab.number >= 4 ? ", " + std::string(name(s)) : "");
      header.push_back(col + " [%]");
      header.push_back("paper");
      header.push_back("agrees");
    }
  std::vector<std::vector<std::string>> rows;
  for (Tuning t : tab.tunings) {
    std::vector<std::string> r{t == Tuning::Baseline ? "w/o EMPC (baseline)" : std::string(name(t))};
    for (Metric m : tab.metrics)
      for (Scenario s : tab.scenarios) {
        const Cell& c = tab.at(t, m, s);
        switch (c.agreement) {
          case Agreement::Reference:
            r.push_back("reference: " + fmt_value(c.value) + " " + std::string(unit(m)));
            r.push_back("reference");
            r.push_back("-");
            break;
          case Agreement::NoRun:
            r.push_back("no run");
            r.push_back(c.paper ? fmt_paper(*c.paper) : "not reported");
            r.push_back("-");
            break;
          default:
            r.push_back(fmt_change(c.change_pct));
            r.push_back(c.paper ? fmt_paper(*c.paper) : "not reported");
            r.push_back(c.agreement == Agreement::NotReported ? "-" : std::string(name(c.agreement)));
        }
      }
    rows.push_back(r);
  }
  return "**" + tab.caption + "**\n\n" + md_table(header, rows);
}

csv::Table to_csv(const PaperTable& tab) {
  csv::Table out;
  out.source = "table" + std::to_string(tab.number);
  std::vector<double> codes;
  for (Tuning t : tab.tunings) codes.push_back(code(t));
  out.add_column("tuning", "code", codes);
  for (Metric m : tab.metrics)
    for (Scenario s : tab.scenarios) {
      const std::string base = std::string(key(m)) + "_" + std::string(key(s));
      std::vector<double> value, change, paper, agrees;
      for (Tuning t : tab.tunings) {
        const Cell& c = tab.at(t, m, s);
        value.push_back(c.value);
        change.push_back(c.change_pct);
        paper.push_back(c.paper ? c.paper->change_pct : kNaN);
        agrees.push_back(agree_value(c.agreement));
      }
      out.add_column(base, std::string(unit(m)), value);
      out.add_column(base + "_change", "%", change);
      out.add_column(base + "_paper", "%", paper);
      out.add_column(base + "_agrees", "1/0", agrees);
    }
  return out;
}

std::string runs_markdown(std::span<const RunResult> runs) {
  const std::vector<std::string> header{
      "scenario",          "MPC",           "window [s]",           "cumulative NOx [ppm.s]",
      "peak NOx [ppm]",    "average soot [%]", "peak soot [%]",     "soot > limit [s]",
      "p_im RMS [kPa]",    "p_im steady RMS [kPa]", "p_im steady offset [kPa]", "p_im steady [s]",
      "chi_egr RMS [%]",   "chi_egr steady RMS [%]", "chi_egr steady offset [%]", "chi_egr steady [s]",
      "torque deficit RMS [N.m]", "smoke limiter active [s]"};
  std::vector<std::vector<std::string>> rows;
  for (const RunResult* r : sorted_runs(runs)) {
    const auto& e = r->emissions;
    std::vector<std::string> row{std::string(name(r->scenario)), std::string(name(r->tuning)),
                                 fmt_value(e.duration_s),         fmt_value(e.cumulative_NOx_ppm_s),
                                 fmt_value(e.peak_NOx_ppm),       fmt_value(e.average_soot_pct),
                                 fmt_value(e.peak_soot_pct),      fmt_value(e.soot_violation_s)};
    for (const auto& tr : {r->p_im_kPa, r->chi_egr_pct}) {
      if (tr) {
        for (double v : {tr->rms, tr->steady_rms, tr->steady_mean, tr->steady_time_s}) row.push_back(fmt_value(v));
      } else {
        row.insert(row.end(), 4, "-");
      }
    }
    if (r->drive) {
      row.push_back(fmt_value(r->drive->torque_deficit_rms_Nm));
      row.push_back(fmt_value(r->drive->smoke_limiter_active_s));
    } else {
      row.insert(row.end(), 2, "-");
    }
    rows.push_back(row);
  }
  return "**Per run: emissions KPIs, soot-limit violation time, airpath tracking error (actual - "
         "EMPC-adjusted target), RMS of the scenario's reference torque minus the delivered torque and the time the "
         "ECU's smoke limiter cuts the fuel**\n\n" +
         md_table(header, rows);
}

csv::Table runs_csv(std::span<const RunResult> runs) {
  const auto sorted = sorted_runs(runs);
  csv::Table out;
  out.source = "runs";
  auto col = [&](std::string n, std::string u, auto get) {
    std::vector<double> v;
    for (const RunResult* r : sorted) v.push_back(get(*r));
    out.add_column(std::move(n), std::move(u), std::move(v));
  };
  col("scenario", "code", [](const RunResult& r) { return double(code(r.scenario)); });
  col("tuning", "code", [](const RunResult& r) { return double(code(r.tuning)); });
  col("window", "s", [](const RunResult& r) { return r.emissions.duration_s; });
  col("cumulative_NOx", "ppm.s", [](const RunResult& r) { return r.emissions.cumulative_NOx_ppm_s; });
  col("peak_NOx", "ppm", [](const RunResult& r) { return r.emissions.peak_NOx_ppm; });
  col("t_peak_NOx", "s", [](const RunResult& r) { return r.emissions.t_peak_NOx_s; });
  col("average_soot", "%", [](const RunResult& r) { return r.emissions.average_soot_pct; });
  col("peak_soot", "%", [](const RunResult& r) { return r.emissions.peak_soot_pct; });
  col("t_peak_soot", "s", [](const RunResult& r) { return r.emissions.t_peak_soot_s; });
  col("soot_violation", "s", [](const RunResult& r) { return r.emissions.soot_violation_s; });
  for (const auto& [prefix, unit_name, member] :
       {std::tuple{signals::p_im, "kPa", &RunResult::p_im_kPa}, std::tuple{signals::chi_egr, "%", &RunResult::chi_egr_pct}}) {
    auto tr = [m = member](const RunResult& r) { return r.*m; };
    const std::string p = prefix, u = unit_name;
    col(p + "_rms", u, [&](const RunResult& r) { return tr(r) ? tr(r)->rms : kNaN; });
    col(p + "_max_abs", u, [&](const RunResult& r) { return tr(r) ? tr(r)->max_abs : kNaN; });
    col(p + "_steady_rms", u, [&](const RunResult& r) { return tr(r) ? tr(r)->steady_rms : kNaN; });
    col(p + "_steady_mean", u, [&](const RunResult& r) { return tr(r) ? tr(r)->steady_mean : kNaN; });
    col(p + "_steady_time", "s", [&](const RunResult& r) { return tr(r) ? tr(r)->steady_time_s : kNaN; });
  }
  // Named as agreed for the sweep (issue 15 reads KPIs by these names).
  col("torque_deficit_rms_Nm", "N.m", [](const RunResult& r) { return r.drive ? r.drive->torque_deficit_rms_Nm : kNaN; });
  col("smoke_limiter_active_s", "s", [](const RunResult& r) { return r.drive ? r.drive->smoke_limiter_active_s : kNaN; });
  return out;
}

namespace {

struct PhysicsRow {
  const RunResult* run;
  double change[4];    // physics % change per metric (0 for the baseline)
  double nn_change[4]; // NN % change per metric
};

std::vector<PhysicsRow> physics_rows(std::span<const RunResult> runs) {
  const auto by = index_runs(runs);
  std::vector<PhysicsRow> rows;
  for (const auto& [k, r] : by) {
    if (!r->physics) continue;
    auto base = by.find({r->scenario, Tuning::Baseline});
    if (base == by.end() || !base->second->physics)
      throw StudyError("physics table: run " + run_name(r->scenario, r->tuning) +
                       " has physics KPIs but its scenario's baseline has none");
    PhysicsRow row{r, {}, {}};
    for (Metric m : kMetrics) {
      const int i = static_cast<int>(m);
      try {
        row.change[i] = kpi::percent_change(metric_value(*r->physics, m), metric_value(*base->second->physics, m));
        row.nn_change[i] = kpi::percent_change(metric_value(r->emissions, m), metric_value(base->second->emissions, m));
      } catch (const std::exception& e) {
        throw StudyError("physics table, " + run_name(r->scenario, r->tuning) + ", " + std::string(name(m)) + ": " +
                         e.what());
      }
    }
    rows.push_back(row);
  }
  if (rows.empty()) throw StudyError("physics table: no run carries physics-model KPIs");
  return rows;
}

}  // namespace

std::string physics_markdown(std::span<const RunResult> runs) {
  std::vector<std::string> header{"scenario", "MPC"};
  for (Metric m : kMetrics) {
    header.push_back(std::string(name(m)) + " [" + std::string(unit(m)) + "]");
    header.push_back("vs w/o EMPC");
    header.push_back("as NN");
  }
  std::vector<std::vector<std::string>> rows;
  for (const PhysicsRow& p : physics_rows(runs)) {
    std::vector<std::string> r{std::string(name(p.run->scenario)), std::string(name(p.run->tuning))};
    const bool base = p.run->tuning == Tuning::Baseline;
    for (Metric m : kMetrics) {
      const int i = static_cast<int>(m);
      r.push_back(fmt_value(metric_value(*p.run->physics, m)));
      r.push_back(base ? "reference" : fmt_change(p.change[i]));
      r.push_back(base ? "-" : direction(p.change[i]) == direction(p.nn_change[i]) ? "yes" : "no");
    }
    rows.push_back(r);
  }
  return "**Second opinion: the same closed-loop runs evaluated by the physics emissions model (\"as NN\": "
         "the change has the direction of the NN's)**\n\n" +
         md_table(header, rows);
}

csv::Table physics_csv(std::span<const RunResult> runs) {
  const auto rows = physics_rows(runs);
  csv::Table out;
  out.source = "physics";
  std::vector<double> sc, tu;
  for (const auto& p : rows) sc.push_back(code(p.run->scenario)), tu.push_back(code(p.run->tuning));
  out.add_column("scenario", "code", sc);
  out.add_column("tuning", "code", tu);
  for (Metric m : kMetrics) {
    const int i = static_cast<int>(m);
    std::vector<double> v, c, a;
    for (const auto& p : rows) {
      const bool base = p.run->tuning == Tuning::Baseline;
      v.push_back(metric_value(*p.run->physics, m));
      c.push_back(base ? 0.0 : p.change[i]);
      a.push_back(base ? kNaN : double(direction(p.change[i]) == direction(p.nn_change[i])));
    }
    out.add_column(std::string(key(m)), std::string(unit(m)), v);
    out.add_column(std::string(key(m)) + "_change", "%", c);
    out.add_column(std::string(key(m)) + "_as_NN", "1/0", a);
  }
  return out;
}

std::vector<std::string> csv_legend() {
  std::string sc = "scenario codes:", tu = "tuning codes:";
  for (Scenario s : kScenarios) sc += " " + std::to_string(code(s)) + " = " + std::string(name(s)) + ";";
  for (Tuning t : kTunings) tu += " " + std::to_string(code(t)) + " = " + std::string(name(t)) + ";";
  return {sc, tu,
          "% change = 100 (run - baseline) / |baseline| against the same scenario's w/o EMPC run; _paper: the "
          "paper's reported change (nan: not reported); _agrees / _as_NN: 1 same direction, 0 opposite, nan: "
          "reference or not reported"};
}

std::vector<std::filesystem::path> write_tables(const std::filesystem::path& dir, std::span<const RunResult> runs) {
  std::filesystem::create_directories(dir);
  std::vector<std::filesystem::path> written;
  std::ostringstream md;
  md << "# Study tables\n\n";
  const auto tables = paper_tables(runs);
  for (const PaperTable& t : tables) {
    md << to_markdown(t) << "\n";
    const auto f = dir / ("table" + std::to_string(t.number) + ".csv");
    auto comments = csv_legend();
    comments.insert(comments.begin(), t.caption);
    csv::write_csv(f, to_csv(t), comments);
    written.push_back(f);
  }
  md << runs_markdown(runs) << "\n";
  csv::write_csv(dir / "runs.csv", runs_csv(runs), csv_legend());
  written.push_back(dir / "runs.csv");
  if (std::any_of(runs.begin(), runs.end(), [](const RunResult& r) { return r.physics.has_value(); })) {
    md << physics_markdown(runs) << "\n";
    csv::write_csv(dir / "physics.csv", physics_csv(runs), csv_legend());
    written.push_back(dir / "physics.csv");
  } else {
    // Said, not silently absent: EmissionsPhysics is calibrated for the DieselAirpath engine, and a system
    // made by `retarget` for another plant leaves it out.
    md << "**No physics second opinion** in these runs: the system has no physics-model component with NOx and soot "
          "(EmissionsPhysics is calibrated for the DieselAirpath engine; `dieselmpc retarget` leaves it out of a system "
          "for another plant, docs/retarget.md).\n\n";
  }
  // Issue 12 item 5's targets, from the same KPIs (targets.hpp).
  const auto checks = item5_targets(runs);
  md << targets_markdown(checks) << "\n";
  auto target_comments = csv_legend();
  std::string codes = "target codes:";
  for (Target t : kTargets) codes += " " + std::to_string(static_cast<int>(t)) + " = " + std::string(description(t)) + ";";
  target_comments.insert(target_comments.begin(),
                         {"Issue 12 item 5 targets (tables.md): value = the network's figure (% change against the "
                          "baseline; peak soot [%] for target 1; network vs physics peak NOx [%] for target 5), "
                          "physics_value = the physics model's (its peak NOx [ppm] for target 5), met = 1 / 0, nan: no run",
                          codes});
  csv::write_csv(dir / "targets.csv", targets_csv(checks), target_comments);
  written.push_back(dir / "targets.csv");
  const auto mdf = dir / "tables.md";
  std::ofstream o(mdf);
  o << md.str();
  if (!o) throw StudyError("study: writing " + mdf.string() + " failed");
  written.insert(written.begin(), mdf);
  return written;
}

}  // namespace dieselmpc::study
