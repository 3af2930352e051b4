#include "dieselmpc/sweep/collect.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/plot/figure.hpp"
#include "dieselmpc/paper/paper_results.hpp"
#include "dieselmpc/paper/plan.hpp"
#include "dieselmpc/sweep/hash.hpp"
#include "dieselmpc/sweep/pareto.hpp"
#include "dieselmpc/text/number.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::sweep {

namespace {

std::string num(double v) { return std::isfinite(v) ? csv::format_number(v) : "nan"; }

std::string short_num(double v) { return std::isfinite(v) ? text::general(v, 4) : "-"; }

// CSV text field: quoted when it holds a comma, quote or newline.
std::string field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) o += c == '"' ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

// A parameter in the Markdown table: a number short, a file by its name.
std::string value_cell(const std::string& v) {
  if (const auto x = csv::parse_number(v)) return short_num(*x);
  return fs::path(v).filename().string();
}

double kpi_of(const RunResultFile& r, const std::string& name) {
  for (const auto& k : r.kpis)
    if (k.name == name) return k.value;
  return NAN;
}

bool has_kpi(const RunResultFile& r, const std::string& name) {
  for (const auto& k : r.kpis)
    if (k.name == name) return true;
  return false;
}

std::string set_value(const RunResultFile& r, const std::string& name) {
  std::string v = "nan";
  for (const auto& [n, x] : r.parameters)
    if (n == name) v = x;  // the last value set is the one the run used
  return v;
}

std::string display(const std::string& tuning) {
  if (tuning == "sweep") return "sweep";
  return std::string(study::name(paper::parse_tunings(tuning).front()));
}

void write_text(const fs::path& f, const std::string& text, std::vector<fs::path>& written) {
  std::ofstream out(f, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw SweepError("writing " + f.string() + " failed");
  written.push_back(f);
}

struct Group {
  std::string scenario, tuning;
  std::size_t point = 0;
  std::vector<const RunResultFile*> runs;
  double x = 0, y = 0, c = NAN;
  bool feasible = true, on_front = false;
  std::size_t dominated_by = 0;
};

}  // namespace

Collected collect(const fs::path& dir, bool figures) {
  Collected c;
  const ManifestHeader m = read_manifest(dir);
  const Spec spec = load_spec(m.spec);
  if (hex64(fnv1a64(spec.text)) != m.spec_text_hash)
    throw SweepError(m.spec.string() + " changed since the sweep in " + dir.string() +
                     " was made: its results belong to the old text (restore it, or run the new spec into another folder)");

  // The outputs: the spec's list, or (outputs = all) the KPIs the first complete result carries.
  std::vector<std::string> outputs = spec.outputs;
  if (outputs.empty()) {
    for (const auto& st : scan(dir, m, {}))
      if (st.state == RunState::Done) {
        for (const auto& k : st.result->kpis) outputs.push_back(k.name);
        break;
      }
  }
  c.runs = scan(dir, m, outputs);
  std::vector<std::string> units(outputs.size());
  for (const auto& st : c.runs) {
    switch (st.state) {
      case RunState::Done: ++c.done; break;
      case RunState::Failed: ++c.failed; break;
      case RunState::Missing: ++c.missing; break;
      case RunState::Invalid: ++c.invalid; break;
    }
    if (st.state == RunState::Done)
      for (std::size_t j = 0; j < outputs.size(); ++j)
        for (const auto& k : st.result->kpis)
          if (k.name == outputs[j]) units[j] = k.unit;
  }

  // sweep.csv: one row per run of the manifest.
  {
    std::ostringstream o;
    o << "# dieselmpc sweep collect " << dir.string() << ": spec " << m.spec.string() << " (spec hash " << m.spec_hash
      << ", binary hash " << m.binary_hash << "); units: ";
    for (std::size_t j = 0; j < outputs.size(); ++j) o << (j ? ", " : "") << outputs[j] << " [" << units[j] << "]";
    o << "\nid,scenario,tuning,seed,point";
    for (const auto& p : spec.parameters) o << "," << field(p.name);
    o << ",status";
    for (const auto& k : outputs) o << "," << k;
    o << "\n";
    for (const auto& st : c.runs) {
      const RunResultFile* r = st.result ? &*st.result : nullptr;
      const char* state = st.state == RunState::Done ? "ok" : st.state == RunState::Failed ? "failed"
                          : st.state == RunState::Missing                              ? "missing"
                                                                                       : "invalid";
      o << st.id << "," << (r ? r->scenario : "") << "," << (r ? r->tuning : "") << ","
        << (r && r->seed ? std::to_string(*r->seed) : "") << "," << (r ? std::to_string(r->point) : "");
      for (const auto& p : spec.parameters) o << "," << (r ? field(set_value(*r, p.name)) : "nan");
      o << "," << state;
      for (const auto& k : outputs) o << "," << (st.state == RunState::Done ? num(kpi_of(*r, k)) : "nan");
      o << "\n";
    }
    write_text(dir / "sweep.csv", o.str(), c.files);
  }
  {
    std::ostringstream o;
    o << "id,engine,host,wall_s,cpu_s\n";
    for (const auto& st : c.runs)
      if (st.result)
        o << st.id << "," << field(st.result->engine) << "," << field(st.result->host) << "," << num(st.result->wall_s) << ","
          << num(st.result->cpu_s) << "\n";
    write_text(dir / "timings.csv", o.str(), c.files);
  }

  // Tunings per scenario, the objectives averaged over the seeds.
  std::vector<Group> groups;
  std::map<std::string, std::size_t> index;
  bool constraint_known = false;
  for (const auto& st : c.runs) {
    if (st.state != RunState::Done) continue;
    const auto& r = *st.result;
    const std::string key = r.scenario + "|" + r.tuning + "|" + std::to_string(r.point);
    auto [it, fresh] = index.emplace(key, groups.size());
    if (fresh) groups.push_back({r.scenario, r.tuning, r.point, {}, 0, 0, NAN, true, false, 0});
    groups[it->second].runs.push_back(&r);
    if (spec.constraint && has_kpi(r, spec.constraint->kpi)) constraint_known = true;
  }
  if (spec.constraint && !constraint_known && c.done)
    c.notes.push_back("constraint " + spec.constraint->kpi + " <= " + short_num(spec.constraint->max) +
                      " not applied: the results carry no KPI '" + spec.constraint->kpi +
                      "' (this build's KPI module does not compute it); the front is unconstrained");
  for (auto& g : groups) {
    double sx = 0, sy = 0, sc = 0;
    for (const auto* r : g.runs) {
      sx += kpi_of(*r, spec.pareto_x);
      sy += kpi_of(*r, spec.pareto_y);
      if (constraint_known) sc += kpi_of(*r, spec.constraint->kpi);
    }
    const double n = static_cast<double>(g.runs.size());
    g.x = sx / n;
    g.y = sy / n;
    if (constraint_known) {
      g.c = sc / n;
      g.feasible = g.c <= spec.constraint->max;
    }
  }
  std::vector<std::string> scenarios;
  for (const auto& s : spec.scenarios) scenarios.push_back(s);

  std::ostringstream md;
  md << "### Pareto front: " << spec.pareto_x << " against " << spec.pareto_y << " (both minimised)\n\n";
  md << "Sweep " << m.spec.filename().string() << ": " << m.ids.size() << " runs, " << c.done << " done";
  if (c.failed) md << ", " << c.failed << " failed";
  if (c.missing) md << ", " << c.missing << " missing";
  if (c.invalid) md << ", " << c.invalid << " with a result that does not check";
  md << ". ";
  if (constraint_known) md << "Constraint: " << spec.constraint->kpi << " <= " << short_num(spec.constraint->max) << ". ";
  if (!spec.seeds.empty()) md << "Objectives averaged over " << spec.seeds.size() << " seeds. ";
  md << "\n";
  for (const auto& n : c.notes) md << "\nNote: " << n << ".\n";

  std::ostringstream pc;
  pc << "scenario,tuning,point,seeds";
  for (const auto& p : spec.parameters) pc << "," << field(p.name);
  pc << "," << spec.pareto_x << "," << spec.pareto_y << ",constraint,feasible,on_front,dominated_by\n";

  for (const auto& sc : scenarios) {
    std::vector<std::size_t> members, sweep_members;
    for (std::size_t i = 0; i < groups.size(); ++i)
      if (groups[i].scenario == sc) {
        members.push_back(i);
        if (groups[i].tuning == "sweep") sweep_members.push_back(i);
      }
    std::vector<ParetoPoint> pts;
    for (auto i : sweep_members) pts.push_back({groups[i].x, groups[i].y, groups[i].feasible});
    const auto front = pareto_front(pts);
    for (auto k : front) groups[sweep_members[k]].on_front = true;
    for (auto i : members)
      for (auto j : sweep_members)
        if (i != j && groups[j].feasible && dominates({groups[j].x, groups[j].y, true}, {groups[i].x, groups[i].y, true}))
          ++groups[i].dominated_by;

    md << "\n#### " << sc << "\n\n| tuning |";
    for (const auto& p : spec.parameters) md << " " << p.name << " |";
    md << " " << spec.pareto_x << " | " << spec.pareto_y << " |";
    if (constraint_known) md << " " << spec.constraint->kpi << " |";
    md << " on the front |\n| --- |";
    for (std::size_t j = 0; j < spec.parameters.size(); ++j) md << " ---: |";
    md << " ---: | ---: |" << (constraint_known ? " ---: |" : "") << " --- |\n";
    auto row = [&](const Group& g) {
      md << "| " << (g.tuning == "sweep" ? "point " + std::to_string(g.point) : display(g.tuning)) << " |";
      for (const auto& p : spec.parameters) md << " " << value_cell(set_value(*g.runs.front(), p.name)) << " |";
      md << " " << short_num(g.x) << " | " << short_num(g.y) << " |";
      if (constraint_known) md << " " << short_num(g.c) << (g.feasible ? "" : " (over)") << " |";
      std::string front = g.on_front ? "yes" : "no";
      if (g.tuning != "sweep")
        front = g.dominated_by == 0 ? "not dominated"
                                    : "dominated by " + std::to_string(g.dominated_by) + " sweep tuning" + (g.dominated_by > 1 ? "s" : "");
      md << " " << front << " |\n";
    };
    for (auto k : front) row(groups[sweep_members[k]]);
    for (auto i : members)
      if (groups[i].tuning != "sweep") row(groups[i]);
    for (auto i : members) {
      const Group& g = groups[i];
      pc << g.scenario << "," << g.tuning << "," << g.point << "," << g.runs.size();
      for (const auto& p : spec.parameters) pc << "," << field(set_value(*g.runs.front(), p.name));
      pc << "," << num(g.x) << "," << num(g.y) << "," << num(g.c) << "," << (g.feasible ? 1 : 0) << "," << (g.on_front ? 1 : 0)
         << "," << g.dominated_by << "\n";
    }

    if (!figures || sweep_members.empty()) continue;
    plot::Figure f;
    f.title = "Pareto front, " + sc;
    f.arrangement = plot::Arrangement::SideBySide;
    f.panel_height_px = 440;
    plot::Panel p;
    // Large values (cumulative NOx is 10^4..10^6 ppm.s) in thousands, so that tick labels stay apart.
    double x_max = 0, y_max = 0;
    for (auto i : members) x_max = std::max(x_max, std::fabs(groups[i].x)), y_max = std::max(y_max, std::fabs(groups[i].y));
    const double xs = x_max >= 1e4 ? 1e-3 : 1.0, ys = y_max >= 1e4 ? 1e-3 : 1.0;
    p.x_label = spec.pareto_x + (xs != 1.0 ? " [x1000]" : "");
    p.y_label = spec.pareto_y + (ys != 1.0 ? " [x1000]" : "");
    plot::Series all, over, fr;
    all.label = "sweep tunings";
    all.line = false, all.marker = plot::Marker::Dot, all.color = plot::palette(8), all.marker_px = 5;
    over.label = constraint_known ? "over the " + spec.constraint->kpi + " limit" : "";
    over.line = false, over.marker = plot::Marker::Cross, over.color = plot::Rgb{170, 170, 170}, over.marker_px = 6;
    fr.label = "Pareto front";
    fr.marker = plot::Marker::Dot, fr.color = plot::palette(0), fr.marker_px = 6;
    for (auto i : sweep_members) {
      auto& s = groups[i].feasible ? all : over;
      s.t.push_back(groups[i].x * xs);
      s.y.push_back(groups[i].y * ys);
    }
    for (auto k : front) fr.t.push_back(groups[sweep_members[k]].x * xs), fr.y.push_back(groups[sweep_members[k]].y * ys);
    if (!all.t.empty()) p.series.push_back(all);
    if (!over.t.empty()) p.series.push_back(over);
    if (!fr.t.empty()) p.series.push_back(fr);
    std::size_t colour = 1;
    for (auto i : members) {
      if (groups[i].tuning == "sweep") continue;
      plot::Series r;
      r.label = display(groups[i].tuning);
      r.line = false, r.marker = plot::Marker::Dot, r.marker_px = 11;
      r.color = groups[i].tuning == "baseline" ? plot::Rgb{0, 0, 0} : plot::palette(colour++);
      r.t = {groups[i].x * xs};
      r.y = {groups[i].y * ys};
      p.series.push_back(r);
    }
    f.panels = {p};
    const fs::path png = dir / ("front_" + sc + ".png"), svg = dir / ("front_" + sc + ".svg");
    plot::save_png(f, png);
    plot::save_svg(f, svg);
    c.files.push_back(png);
    c.files.push_back(svg);
  }

  if (c.failed || c.invalid || c.missing) {
    md << "\n#### Runs without a result\n\n";
    for (const auto& st : c.runs)
      if (st.state != RunState::Done) {
        std::string why = st.why;
        for (auto& ch : why)
          if (ch == '\n') ch = ' ';
        md << "- " << st.id << ": " << (st.state == RunState::Failed ? "failed: " : "") << why << "\n";
      }
  }
  write_text(dir / "pareto.csv", pc.str(), c.files);
  c.report_markdown = md.str();
  write_text(dir / "pareto.md", c.report_markdown, c.files);
  return c;
}

}  // namespace dieselmpc::sweep
