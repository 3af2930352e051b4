// The study's figures as plot::Figure descriptions, from recorded results tables (csv::Table, the
// CsvRecorder layout): like the paper's Figs 3, 5, 7-10 (NOx and soot over time, the baseline against
// EMPC tunings) and Figs 4, 6 (p_im, chi_egr and fuel: look-up target, EMPC-adjusted target, actual).
// Column names are parameters because the system file names the components ("mpc.p_im_adj").
#pragma once

#include <optional>
#include <span>
#include <string>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/kpi/kpi.hpp"
#include "dieselmpc/plot/figure.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::study {

struct LabelledResults {
  std::string label;            // legend entry, e.g. "w/o EMPC", "EMPC-B"
  const csv::Table* results;    // not owned
};

struct EmissionsColumns {
  std::string time = "time", NOx = signals::NOx, soot = signals::soot;
};

struct AirpathColumns {
  std::string time = "time";
  std::string p_im_trg = signals::p_im_trg, p_im_adj = signals::p_im_adj, p_im = signals::p_im;
  std::string chi_egr_trg = signals::chi_egr_trg, chi_egr_adj = signals::chi_egr_adj, chi_egr = signals::chi_egr;
  std::string w_inj_trg = signals::w_inj_trg, w_inj_adj = signals::w_inj_adj;
  std::string w_inj;  // the fuel the plant received, when recorded apart from w_inj_adj; empty = not drawn
};

// Two stacked panels, (a) NOx and (b) soot, one series per run in the given order (the first in
// black: put the baseline first), samples inside `window` only; the soot limit as a dashed red line
// when given. Throws csv::CsvError naming the table and a missing column.
plot::Figure emissions_figure(const std::string& title, std::span<const LabelledResults> runs,
                              const EmissionsColumns& columns = {}, std::optional<double> soot_max_pct = {},
                              kpi::Window window = {});

// The event behind an issue-12 target check, over a short window: (a) NOx and (b) soot of each run by the loop's
// network (solid) and the physics model (dashed, same colour), (c) the fuel the plant received and (d) the EGR rate,
// when the columns are given (empty: panel left out). Says at a glance whether a peak is the engine's (both models
// see it) or the network's (only the NN does), and what the controller did.
struct EventColumns {
  std::string time = "time";
  std::string nn_NOx, nn_soot, physics_NOx, physics_soot;
  std::string w_inj, chi_egr;  // optional
};
plot::Figure event_figure(const std::string& title, std::span<const LabelledResults> runs, const EventColumns& columns,
                          std::optional<double> soot_max_pct, kpi::Window window);

// Three stacked panels, (a) p_im, (b) chi_egr, (c) fuel: the look-up target (grey, dashed), the
// EMPC-adjusted target (red, dotted) and the actual signal (black).
plot::Figure airpath_figure(const std::string& title, const csv::Table& results, const AirpathColumns& columns = {},
                            kpi::Window window = {});

}  // namespace dieselmpc::study
