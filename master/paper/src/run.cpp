#include "dieselmpc/paper/run.hpp"
#include "dieselmpc/paper/targets.hpp"
#include "dieselmpc/kpi/idle.hpp"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <optional>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/paper/result_figures.hpp"
#include "dieselmpc/observers/series_recorder.hpp"
#include "dieselmpc/plot/figure.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::paper {

namespace {

std::string label(study::Scenario s, study::Tuning t) { return std::string(file_key(s)) + " " + std::string(file_key(t)); }

template <class... A>
std::string fmt(const char* f, A... a) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a...);
  return buf;
}

// Progress lines at every quarter of the run, and the controller's soot limit as initialized.
class RunProgress : public master::Observer {
public:
  RunProgress(std::string label, const ProgressSink& sink, std::optional<std::size_t> soot_max)
      : label_(std::move(label)), sink_(sink), soot_max_(soot_max) {}
  void started(const master::Execution& exe) override {
    if (soot_max_) soot_max_pct = exe.value(*soot_max_);
    span_ = exe.stop_time() - exe.start_time();
    next_ = 0.25;
  }
  void stepped(const master::Execution& exe) override {
    if (!sink_ || span_ <= 0) return;
    const double f = (exe.time() - exe.start_time()) / span_;
    if (f + 1e-12 < next_ || next_ > 0.76) return;  // 25, 50, 75 %; the end is reported by the study
    const double wall = exe.wall_seconds();
    sink_(label_ + ": " + fmt("%.0f%% (%.0f of %.0f s simulated, %.1f s wall, ETA %.0f s)", 100 * next_,
                              exe.time(), exe.stop_time(), wall, wall * (1 - f) / f));
    next_ += 0.25;
  }
  double soot_max_pct = std::numeric_limits<double>::infinity();

private:
  std::string label_;
  const ProgressSink& sink_;
  std::optional<std::size_t> soot_max_;
  double span_ = 0, next_ = 0.25;
};

std::string col(const std::string& component, const char* var) { return component + "." + var; }

}  // namespace

std::string display_name(const RunOutcome& r) {
  return std::string(study::name(r.scenario)) + " " + std::string(study::name(r.tuning));
}

fs::path series_file(const StudyOptions& o, study::Scenario s, study::Tuning t) {
  return o.out_dir / "runs" / (std::string(file_key(s)) + "_" + std::string(file_key(t)) + ".csv");
}

fs::path airpath_figure_file(const StudyOptions& o, study::Scenario s, study::Tuning t) {
  return o.out_dir / "figures" / ("airpath_" + std::string(file_key(s)) + "_" + std::string(file_key(t)) + ".png");
}

fs::path target_figure_file(const StudyOptions& o, study::Target target, study::Scenario s, study::Tuning t) {
  std::string slug;
  for (char ch : study::label(target)) slug += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
  return o.out_dir / "figures" /
         ("target_" + slug + "_" + std::string(file_key(s)) + "_" + std::string(file_key(t)) + ".png");
}

study::RunResult run_kpis(const StudyPlan& plan, study::Scenario s, study::Tuning t, const csv::Table& series,
                          double warmup_s, double soot_max_pct) {
  const LoopNames& n = plan.options.names;
  const kpi::Window w = kpi::Window::after_warmup(warmup_s);
  const kpi::EmissionsOptions eo{w, soot_max_pct};
  study::RunResult r{s, t, kpi::emissions_kpi(series, "time", col(n.emissions, signals::NOx), col(n.emissions, signals::soot), eo), {}, {}, {}, {}, {}};
  if (plan.has_physics) r.physics = kpi::emissions_kpi(series, "time", col(n.physics, signals::NOx), col(n.physics, signals::soot), eo);
  // Actual against the EMPC-adjusted target (what the airpath MPC is asked to track), in the same unit.
  auto tracking = [&](const char* actual, const char* target, double band) {
    const std::string a = col(n.plant, actual), g = col(n.controller, target);
    if (series.unit(a) != series.unit(g))
      throw PaperError(series.source + ": " + a + " [" + series.unit(a) + "] and its target " + g + " [" + series.unit(g) +
                       "] are in different units");
    return kpi::tracking_kpi(series, "time", g, a, {w, band, plan.options.steady_min_s});
  };
  r.p_im_kPa = tracking(signals::p_im, signals::p_im_adj, plan.options.steady_band_p_im_kPa);
  r.chi_egr_pct = tracking(signals::chi_egr, signals::chi_egr_adj, plan.options.steady_band_chi_egr_pct);
  // The EGR command at idle, on the cycles (the step/ramp case has no idle; its least speed is a plateau).
  if (s != study::Scenario::StepRamp && series.find(signals::N_e) && series.find(col(n.controller, signals::u_egr)))
    r.idle_egr = kpi::idle_oscillation(series.column("time"), series.column(signals::N_e),
                                       series.column(col(n.controller, signals::u_egr)), {.window = w});
  // Requested (the scenario's reference torque, linear between its samples) minus delivered brake torque, and
  // the smoke limiter's time.
  const cycles::Scenario& sc = plan.scenario(s).inputs;
  if (plan.has_drive) {
    const std::vector<double>& t = series.column("time");
    std::vector<double> M_req(t.size());
    for (std::size_t i = 0; i < t.size(); ++i) {
      const auto it = std::upper_bound(sc.t_s.begin(), sc.t_s.end(), t[i]);
      const std::size_t k = static_cast<std::size_t>(it - sc.t_s.begin());
      if (k == 0 || k == sc.t_s.size()) {
        M_req[i] = k == 0 ? sc.M_ref_Nm.front() : sc.M_ref_Nm.back();
      } else {
        const double f = (t[i] - sc.t_s[k - 1]) / (sc.t_s[k] - sc.t_s[k - 1]);
        M_req[i] = sc.M_ref_Nm[k - 1] + f * (sc.M_ref_Nm[k] - sc.M_ref_Nm[k - 1]);
      }
    }
    const std::string flag = col(n.plant, "smoke_limiter_active");
    const std::span<const double> active = series.find(flag) ? std::span<const double>(series.column(flag)) : std::span<const double>();
    r.drive = kpi::drive_kpi(t, M_req, series.column(col(n.plant, signals::M_e)), active, w);
  }
  return r;
}

RunOutcome run_one(const StudyPlan& plan, study::Scenario s, study::Tuning t, const ProgressSink& progress) {
  const StudyOptions& o = plan.options;
  RunSetup setup;
  setup.label = label(s, t);
  for (const auto& v : plan.tuning(t).values) setup.parameters.emplace_back(o.names.controller + "." + v.name, v.value);
  setup.parameters.insert(setup.parameters.end(), plan.param_overrides.begin(), plan.param_overrides.end());
  setup.csv = series_file(o, s, t);
  if (o.figures) setup.airpath_figure = airpath_figure_file(o, s, t);
  return run_one(plan, s, t, setup, progress);
}

RunOutcome run_one(const StudyPlan& plan, study::Scenario s, study::Tuning t, const RunSetup& setup,
                   const ProgressSink& progress) {
  const StudyOptions& o = plan.options;
  const LoopNames& n = o.names;
  const ScenarioInputs& in = plan.scenario(s);
  RunOutcome r;
  r.scenario = s;
  r.tuning = t;
  r.csv = setup.csv;
  r.warmup_s = in.inputs.warmup_s;
  const auto t0 = std::chrono::steady_clock::now();

  // FMU warnings and errors of this run (its own instances: called from this thread only), each once.
  std::vector<std::string> log;
  master::ExecutionOptions eo;
  eo.start = 0;
  eo.stop = in.stop_s;
  eo.step = plan.step_s;
  eo.time_components = true;
  eo.log_sink = [&log](const std::string& inst, fmi2Status st, const std::string&, const std::string& msg) {
    if (st < fmi2Warning || log.size() >= 20) return;
    std::string line = "[" + inst + "] " + master::to_string(st) + ": " + msg;
    if (std::find(log.begin(), log.end(), line) == log.end()) log.push_back(std::move(line));
  };
  std::unique_ptr<master::Execution> exe;
  std::shared_ptr<master::SeriesRecorder> recorded;
  std::shared_ptr<RunProgress> watch;
  // The run's CSV, when kept, holds 10 significant digits (far below the models' accuracy; a full WHTC run is
  // ~20 MB, not ~30); the KPIs are taken live from the same rows at the same digits, so the tables are those
  // of the shipped CSV.
  constexpr int kSeriesDigits = 10;
  const std::string source = r.csv.empty() ? setup.label : r.csv.string();
  try {
    if (!r.csv.empty()) fs::create_directories(r.csv.parent_path());
    exe = std::make_unique<master::Execution>(*plan.system, eo);
    for (const auto& [name, value] : setup.parameters) exe->set_parameter(name, value);
    exe->set_inputs(in.inputs.as_inputs());  // N_e and w_inj_trg (checked by the plan); M_e_ref feeds nothing
    std::optional<std::size_t> soot_max;
    if (plan.system->components()[*plan.system->find_component(n.controller)].fmu->model_description().find("soot_max"))
      soot_max = exe->add_signal(col(n.controller, "soot_max"));
    recorded = master::record_series(*exe, plan.recorded, o.record_every);
    recorded->set_significant_digits(kSeriesDigits);
    recorded->set_source(source);
    if (!r.csv.empty()) recorded->write_csv(r.csv);  // the same rows and digits, each value formatted once
    watch = std::make_shared<RunProgress>(setup.label, progress, soot_max);
    exe->add_observer(watch);
    r.summary = exe->run();
    r.ok = true;
  } catch (const std::exception& e) {
    r.error = e.what();  // the master's message names component, time and status, with the FMU's log
    r.summary.failed = true;
    r.summary.failure = e.what();
    r.summary.start_time = 0;
    r.summary.stop_time = in.stop_s;
    r.summary.end_time = exe ? exe->time() : 0;
    r.summary.steps = exe ? exe->steps_done() : 0;
    r.summary.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  exe.reset();  // frees the instances (they may still log)
  r.fmu_log = std::move(log);
  r.rows = recorded ? recorded->rows() : 0;
  if (watch) r.soot_max_pct = watch->soot_max_pct;
  for (std::size_t i = 0; i < r.summary.do_step_seconds.size(); ++i)
    r.components.push_back({plan.system->components()[i].name, r.summary.do_step_seconds[i],
                            i < r.summary.do_step_cpu_seconds.size() ? r.summary.do_step_cpu_seconds[i] : 0.0});
  if (!r.ok) return r;

  // KPIs and figures from the rows recorded live (the CSV's rows, at its digits).
  const auto e0 = std::chrono::steady_clock::now();
  try {
    csv::Table series = recorded->take_table();
    r.result = run_kpis(plan, s, t, series, r.warmup_s, r.soot_max_pct);
    if (!setup.airpath_figure.empty()) {
      study::AirpathColumns a;
      a.p_im_trg = col(n.controller, signals::p_im_trg);
      a.p_im_adj = col(n.controller, signals::p_im_adj);
      a.p_im = col(n.plant, signals::p_im);
      a.chi_egr_trg = col(n.controller, signals::chi_egr_trg);
      a.chi_egr_adj = col(n.controller, signals::chi_egr_adj);
      a.chi_egr = col(n.plant, signals::chi_egr);
      a.w_inj_trg = signals::w_inj_trg;
      a.w_inj_adj = col(n.controller, signals::w_inj_adj);
      if (series.find(col(n.plant, "w_inj_used"))) a.w_inj = col(n.plant, "w_inj_used");
      // Titles fit the figure (about 55 characters at the title's font size).
      const std::string title = std::string(study::name(s)) + ", " + std::string(study::name(t)) + ": airpath and fuel";
      fs::create_directories(setup.airpath_figure.parent_path());
      const plot::Figure figure = study::airpath_figure(title, series, a, kpi::Window::after_warmup(r.warmup_s));
      plot::save_png(figure, setup.airpath_figure);
      plot::save_pdf(figure, fs::path(setup.airpath_figure).replace_extension(".pdf"));  // vector copy for print
    }
    // Keep only what the comparison figures need (a WHTC run holds ~40 columns x 38 000 rows).
    csv::Table kept;
    kept.source = series.source;
    std::vector<std::string> names{"time", col(n.emissions, signals::NOx), col(n.emissions, signals::soot)};
    if (plan.has_physics) names.insert(names.end(), {col(n.physics, signals::NOx), col(n.physics, signals::soot)});
    // And what the target figures show of the cause (fuel received, EGR rate), when recorded.
    for (const auto& c : {col(n.plant, "w_inj_used"), col(n.plant, signals::chi_egr)})
      if (series.find(c)) names.push_back(c);
    for (const auto& c : names) {
      const std::size_t i = series.index(c);
      kept.add_column(c, series.units[i], std::move(series.data[i]));
    }
    r.series = std::move(kept);
  } catch (const std::exception& e) {
    r.ok = false;
    r.error = std::string("after the run, evaluating ") + source + ": " + e.what();
  }
  r.evaluation_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - e0).count();
  return r;
}

}  // namespace dieselmpc::paper
