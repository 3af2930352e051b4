#include "figures.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "dieselmpc/paper/result_figures.hpp"
#include "dieselmpc/plot/figure.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::paper {

namespace {

using study::Scenario;
using study::Tuning;

// The comparison figures, as the paper draws them (its Sec. 4): which runs against the baseline.
struct ComparisonFigure {
  const char* file;
  Scenario scenario;
  std::vector<Tuning> tunings;
  bool soot_limit;
  const char* title;
  const char* paper;  // the paper figure it corresponds to
};

const std::vector<ComparisonFigure>& comparison_figures() {
  static const std::vector<ComparisonFigure> f{
      {"step_ramp_emissions_no_soot_limit", Scenario::StepRamp, {Tuning::A, Tuning::B}, false,
       "step/ramp, no soot limit: NOx, soot",
       "NOx and soot with different NOx penalties, fuel tip-in/tip-out then speed ramp (fig:case 1 NOx compare)"},
      {"step_ramp_emissions_soot_limit", Scenario::StepRamp, {Tuning::C, Tuning::D}, true,
       "step/ramp, soot limit: NOx, soot",
       "the same with the soot limit (fig:case 1 Soot compare)"},
      {"ftp_emissions", Scenario::Ftp, {Tuning::B, Tuning::C}, true, "FTP: NOx, soot",
       "NOx and soot over the FTP (fig:FTP compare)"},
      {"whtc_emissions", Scenario::Whtc, {Tuning::B, Tuning::C}, true, "WHTC: NOx, soot",
       "NOx and soot over the WHTC (fig:WHTC compare)"},
  };
  return f;
}

}  // namespace

std::vector<FigureEntry> write_figures(const StudyPlan& plan, const StudyRun& st, std::vector<std::string>& problems) {
  std::vector<FigureEntry> out;
  const LoopNames& n = plan.options.names;
  const fs::path dir = plan.options.out_dir / "figures";
  fs::create_directories(dir);
  for (const auto& spec : comparison_figures()) {
    if (!std::count(plan.options.scenarios.begin(), plan.options.scenarios.end(), spec.scenario)) continue;
    std::vector<const RunOutcome*> runs;
    for (Tuning t : std::vector<Tuning>{Tuning::Baseline, spec.tunings[0], spec.tunings[1]}) {
      const RunOutcome* r = st.find(spec.scenario, t);
      if (r && r->ok && r->series) runs.push_back(r);
    }
    if (runs.empty() || (runs.size() == 1 && runs[0]->tuning == Tuning::Baseline)) continue;  // nothing to compare
    std::optional<double> limit;
    if (spec.soot_limit)
      for (const auto* r : runs)
        if (r->tuning != Tuning::Baseline && std::isfinite(r->soot_max_pct)) limit = r->soot_max_pct;
    std::vector<study::LabelledResults> labelled;
    for (const auto* r : runs) labelled.push_back({std::string(study::name(r->tuning)), &*r->series});
    const kpi::Window w = kpi::Window::after_warmup(runs[0]->warmup_s);
    auto draw = [&](const std::string& model, const std::string& component, const std::string& suffix) {
      const fs::path file = dir / (std::string(spec.file) + suffix + ".png");
      try {
        const plot::Figure figure = study::emissions_figure(std::string(spec.title) + " (" + model + ")", labelled,
                                                            {"time", component + "." + signals::NOx, component + "." + signals::soot}, limit, w);
        plot::save_png(figure, file);
        plot::save_pdf(figure, fs::path(file).replace_extension(".pdf"));  // vector copy for print
        out.push_back({file, std::string("like the paper's ") + spec.paper + "; by the " +
                                 (model == "NN" ? "NN (the loop's model)" : "physics model (second opinion)")});
      } catch (const std::exception& e) {
        problems.push_back(file.string() + ": " + e.what());
      }
    };
    draw("NN", n.emissions, "");
    if (plan.has_physics) draw("physics model", n.physics, "_physics");
  }
  for (const auto& r : st.runs)
    if (r.ok && plan.options.figures)
      out.push_back({airpath_figure_file(plan.options, r.scenario, r.tuning),
                     "p_im, chi_egr, fuel of " + display_name(r) + ": look-up target, EMPC-adjusted target, actual" +
                         (r.scenario == Scenario::StepRamp && r.tuning == Tuning::B ? " (like the paper's fig:case 1 input wo soot lim)"
                          : r.scenario == Scenario::StepRamp && r.tuning == Tuning::D ? " (like the paper's fig:case 1 input wi soot lim)"
                                                                                     : "")});
  return out;
}

std::vector<FigureEntry> write_target_figures(const StudyPlan& plan, const StudyRun& st,
                                              std::span<const study::TargetCheck> checks, std::vector<std::string>& problems) {
  std::vector<FigureEntry> out;
  const LoopNames& n = plan.options.names;
  const fs::path dir = plan.options.out_dir / "figures";
  for (const study::TargetCheck& c : checks) {
    if (c.verdict != study::Verdict::NotMet) continue;
    const bool nox = c.target == study::Target::TipInNnVsPhysics;
    if (!nox && c.target != study::Target::PeakSootLowered && c.target != study::Target::NoPeakPinned) continue;
    const RunOutcome* r = st.find(c.scenario, c.tuning);
    if (!r || !r->ok || !r->series || !r->result) continue;
    std::vector<const RunOutcome*> runs;
    const RunOutcome* base = st.find(c.scenario, Tuning::Baseline);
    if (c.target == study::Target::PeakSootLowered && base && base->ok && base->series) runs.push_back(base);
    runs.push_back(r);
    std::vector<study::LabelledResults> labelled;
    for (const auto* x : runs) labelled.push_back({std::string(study::name(x->tuning)), &*x->series});
    // The run's own peak, a few seconds either side (the tip-in's NOx transient is faster than a soot event).
    const double t_event = nox ? r->result->emissions.t_peak_NOx_s : r->result->emissions.t_peak_soot_s;
    const double half_s = nox ? 1.5 : 3.0;
    study::EventColumns cols;
    cols.nn_NOx = n.emissions + "." + signals::NOx, cols.nn_soot = n.emissions + "." + signals::soot;
    if (plan.has_physics) cols.physics_NOx = n.physics + "." + signals::NOx, cols.physics_soot = n.physics + "." + signals::soot;
    if (r->series->find(n.plant + ".w_inj_used")) cols.w_inj = n.plant + ".w_inj_used";
    if (r->series->find(n.plant + "." + signals::chi_egr)) cols.chi_egr = n.plant + "." + signals::chi_egr;
    const std::string key = std::string(study::label(c.target));
    const fs::path file = target_figure_file(plan.options, c.target, c.scenario, c.tuning);
    try {
      fs::create_directories(dir);
      const plot::Figure figure = study::event_figure(
          std::string(study::name(c.scenario)) + " " + std::string(study::name(c.tuning)) + ": " + key + " (not met)",
          labelled, cols, std::isfinite(r->soot_max_pct) ? std::optional<double>(r->soot_max_pct) : std::nullopt,
          {t_event - half_s, t_event + half_s});
      plot::save_png(figure, file);
      plot::save_pdf(figure, fs::path(file).replace_extension(".pdf"));
      out.push_back({file, "issue 12 item 5 target not met, " + key + ", " + std::string(study::name(c.scenario)) + " " +
                               std::string(study::name(c.tuning)) + ": the " + (nox ? "NOx" : "soot") +
                               " peak by the NN (solid) and the physics model (dashed), fuel received, EGR rate"});
    } catch (const std::exception& e) {
      problems.push_back(file.string() + ": " + e.what());
    }
  }
  return out;
}

}  // namespace dieselmpc::paper
