#include "dieselmpc/paper/result_figures.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::study {
namespace {

plot::Series series(const csv::Table& tab, const std::string& time, const std::string& column, std::string label,
                    const kpi::Window& w) {
  const auto& t = tab.column(time);
  const auto& y = tab.column(column);
  plot::Series s;
  s.label = std::move(label);
  for (std::size_t i = 0; i < t.size(); ++i)
    if (t[i] >= w.t_begin && t[i] <= w.t_end) s.t.push_back(t[i]), s.y.push_back(y[i]);
  return s;
}

std::string axis_label(const csv::Table& tab, const std::string& column, const std::string& quantity,
                       const std::string& default_unit) {
  const std::string& u = tab.unit(column);
  return quantity + " [" + (u.empty() ? default_unit : u) + "]";
}

}  // namespace

plot::Figure emissions_figure(const std::string& title, std::span<const LabelledResults> runs,
                              const EmissionsColumns& c, std::optional<double> soot_max_pct, kpi::Window window) {
  if (runs.empty()) throw std::invalid_argument("emissions_figure '" + title + "': no runs");
  plot::Figure f;
  f.title = title;
  plot::Panel nox, soot;
  nox.title = "(a) NOx";
  soot.title = "(b) soot";
  nox.y_label = axis_label(*runs.front().results, c.NOx, signals::NOx, "ppm");
  soot.y_label = axis_label(*runs.front().results, c.soot, signals::soot, "%");
  for (const auto& r : runs) {
    nox.series.push_back(series(*r.results, c.time, c.NOx, r.label, window));
    soot.series.push_back(series(*r.results, c.time, c.soot, r.label, window));
  }
  if (soot_max_pct) soot.ref_lines.push_back({*soot_max_pct, "soot limit"});
  f.panels = {nox, soot};
  return f;
}

plot::Figure event_figure(const std::string& title, std::span<const LabelledResults> runs, const EventColumns& c,
                          std::optional<double> soot_max_pct, kpi::Window window) {
  if (runs.empty()) throw std::invalid_argument("event_figure '" + title + "': no runs");
  plot::Figure f;
  f.title = title;
  f.panel_height_px = 200;
  const csv::Table& first = *runs.front().results;
  auto panel = [&](std::string name, const std::string& nn, const std::string& physics, const std::string& quantity,
                   const std::string& unit) {
    plot::Panel p;
    p.title = std::move(name);
    p.y_label = axis_label(first, nn, quantity, unit);
    for (std::size_t i = 0; i < runs.size(); ++i) {
      plot::Series a = series(*runs[i].results, c.time, nn, runs[i].label + (physics.empty() ? "" : ", NN"), window);
      a.color = plot::palette(i);
      p.series.push_back(a);
      if (physics.empty()) continue;
      plot::Series b = series(*runs[i].results, c.time, physics, runs[i].label + ", physics", window);
      b.color = a.color, b.dash = plot::Dash::Dashed;
      p.series.push_back(b);
    }
    return p;
  };
  f.panels = {panel("(a) NOx", c.nn_NOx, c.physics_NOx, signals::NOx, "ppm"),
              panel("(b) soot", c.nn_soot, c.physics_soot, signals::soot, "%")};
  if (soot_max_pct) f.panels[1].ref_lines.push_back({*soot_max_pct, "soot limit"});
  if (!c.w_inj.empty()) f.panels.push_back(panel("(c) fuel received", c.w_inj, "", signals::w_inj, "mg/stroke"));
  if (!c.chi_egr.empty())
    f.panels.push_back(panel(std::string(c.w_inj.empty() ? "(c)" : "(d)") + " EGR rate", c.chi_egr, "", signals::chi_egr, "%"));
  return f;
}

plot::Figure airpath_figure(const std::string& title, const csv::Table& tab, const AirpathColumns& c,
                            kpi::Window window) {
  plot::Figure f;
  f.title = title;
  f.panel_height_px = 220;
  auto panel = [&](std::string name, const std::string& quantity, const std::string& unit, const std::string& trg,
                   const std::string& adj, const std::string& act) {
    plot::Panel p;
    p.title = std::move(name);
    p.y_label = axis_label(tab, act.empty() ? adj : act, quantity, unit);
    plot::Series t = series(tab, c.time, trg, "look-up target", window);
    t.color = plot::palette(8), t.dash = plot::Dash::Dashed;
    plot::Series a = series(tab, c.time, adj, "EMPC target", window);
    a.color = plot::palette(2), a.dash = plot::Dash::Dotted;
    p.series = {t, a};
    if (!act.empty()) {
      plot::Series y = series(tab, c.time, act, "actual", window);
      y.color = plot::palette(0);
      p.series.push_back(y);
    }
    return p;
  };
  f.panels = {panel("(a) p_im", signals::p_im, "kPa", c.p_im_trg, c.p_im_adj, c.p_im),
              panel("(b) chi_egr", signals::chi_egr, "%", c.chi_egr_trg, c.chi_egr_adj, c.chi_egr),
              panel("(c) fuel", signals::w_inj, "mg/stroke", c.w_inj_trg, c.w_inj_adj, c.w_inj)};
  return f;
}

}  // namespace dieselmpc::study
