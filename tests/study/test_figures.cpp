#include <gtest/gtest.h>

#include <cmath>

#include "dieselmpc/plot/figure.hpp"
#include "dieselmpc/paper/result_figures.hpp"

using namespace dieselmpc;
using namespace dieselmpc::study;

namespace {

csv::Table results(double nox_scale) {
  csv::Table t;
  t.source = "hand.csv";
  std::vector<double> time, nox, soot, pt, pa, p, ct, ca, c, wt, wa;
  for (int i = 0; i <= 100; ++i) {
    const double s = i * 0.5;
    time.push_back(s);
    nox.push_back(nox_scale * (500 + 10 * std::sin(s)));
    soot.push_back(2 + std::cos(s));
    pt.push_back(150), pa.push_back(145), p.push_back(144 + 0.1 * i);
    ct.push_back(20), ca.push_back(18), c.push_back(17.5);
    wt.push_back(60), wa.push_back(58);
  }
  t.add_column("time", "s", time);
  t.add_column("emis.NOx", "ppm", nox);
  t.add_column("emis.soot", "%", soot);
  t.add_column("p_im_trg", "kPa", pt);
  t.add_column("p_im_adj", "kPa", pa);
  t.add_column("p_im", "kPa", p);
  t.add_column("chi_egr_trg", "%", ct);
  t.add_column("chi_egr_adj", "%", ca);
  t.add_column("chi_egr", "", c);
  t.add_column("w_inj_trg", "mg/stroke", wt);
  t.add_column("w_inj_adj", "mg/stroke", wa);
  return t;
}

}  // namespace

TEST(Figures, EmissionsBaselineAgainstTuningsInTheWindow) {
  const csv::Table base = results(1.0), b = results(0.9);
  const std::vector<LabelledResults> runs{{"w/o EMPC", &base}, {"EMPC-B", &b}};
  EmissionsColumns cols;
  cols.NOx = "emis.NOx", cols.soot = "emis.soot";
  const plot::Figure f = emissions_figure("FTP", runs, cols, 2.5, kpi::Window{10, 40});
  ASSERT_EQ(f.panels.size(), 2u);
  EXPECT_EQ(f.panels[0].y_label, "NOx [ppm]");
  EXPECT_EQ(f.panels[1].y_label, "soot [%]");
  ASSERT_EQ(f.panels[0].series.size(), 2u);
  EXPECT_EQ(f.panels[0].series[1].label, "EMPC-B");
  const auto& s = f.panels[0].series[1];
  ASSERT_EQ(s.t.size(), 61u);  // 10, 10.5, ..., 40
  EXPECT_DOUBLE_EQ(s.t.front(), 10);
  EXPECT_DOUBLE_EQ(s.t.back(), 40);
  EXPECT_DOUBLE_EQ(s.y.front(), 0.9 * (500 + 10 * std::sin(10.0)));
  ASSERT_EQ(f.panels[1].ref_lines.size(), 1u);
  EXPECT_DOUBLE_EQ(f.panels[1].ref_lines[0].y, 2.5);
  EXPECT_NO_THROW(plot::render(f));
  try {
    emissions_figure("FTP", runs);  // default column "NOx" is not in the table
    FAIL();
  } catch (const csv::CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("NOx"), std::string::npos) << e.what();
  }
  EXPECT_THROW(emissions_figure("FTP", {}), std::invalid_argument);
}

TEST(Figures, AirpathTargetsAdjustedAndActual) {
  const csv::Table r = results(1.0);
  const plot::Figure f = airpath_figure("step/ramp, EMPC-B", r);
  ASSERT_EQ(f.panels.size(), 3u);
  EXPECT_EQ(f.panels[0].y_label, "p_im [kPa]");
  EXPECT_EQ(f.panels[1].y_label, "chi_egr [%]");  // no unit in the table: the interface unit
  EXPECT_EQ(f.panels[2].y_label, "w_inj [mg/stroke]");
  ASSERT_EQ(f.panels[0].series.size(), 3u);
  EXPECT_EQ(f.panels[0].series[0].label, "look-up target");
  EXPECT_EQ(f.panels[0].series[1].label, "EMPC target");
  EXPECT_EQ(f.panels[0].series[2].label, "actual");
  EXPECT_DOUBLE_EQ(f.panels[0].series[2].y[10], 145);
  EXPECT_EQ(f.panels[0].series[0].dash, plot::Dash::Dashed);
  EXPECT_EQ(f.panels[2].series.size(), 2u);  // fuel: no separate actual column
  EXPECT_EQ(plot::render(f).width, f.width_px);
  AirpathColumns cols;
  cols.w_inj = "w_inj";
  EXPECT_THROW(airpath_figure("x", r, cols), csv::CsvError);
}

// The event figure of a target check: NN solid and physics dashed in the run's colour, the fuel and EGR panels only
// when their columns are given, samples inside the window.
TEST(Figures, EventFigureNnAgainstPhysicsAroundThePeak) {
  const csv::Table base = results(1.0), d = results(1.2);
  const std::vector<LabelledResults> runs{{"w/o EMPC", &base}, {"EMPC-D", &d}};
  EventColumns cols;
  cols.nn_NOx = "emis.NOx", cols.nn_soot = "emis.soot", cols.physics_NOx = "p_im", cols.physics_soot = "chi_egr_adj";
  cols.w_inj = "w_inj_adj", cols.chi_egr = "chi_egr";
  const plot::Figure f = event_figure("FTP EMPC-D", runs, cols, 5.0, kpi::Window{20, 23});
  ASSERT_EQ(f.panels.size(), 4u);
  EXPECT_EQ(f.panels[0].title, "(a) NOx");
  EXPECT_EQ(f.panels[3].title, "(d) EGR rate");
  ASSERT_EQ(f.panels[0].series.size(), 4u);  // two runs x (NN, physics)
  EXPECT_EQ(f.panels[0].series[2].label, "EMPC-D, NN");
  EXPECT_EQ(f.panels[0].series[3].label, "EMPC-D, physics");
  EXPECT_EQ(f.panels[0].series[3].dash, plot::Dash::Dashed);
  EXPECT_EQ(f.panels[0].series[2].dash, plot::Dash::Solid);
  EXPECT_EQ(f.panels[0].series[3].color, f.panels[0].series[2].color);
  EXPECT_NE(f.panels[0].series[0].color, f.panels[0].series[2].color);
  ASSERT_EQ(f.panels[0].series[2].t.size(), 7u);  // 20, 20.5, ..., 23
  EXPECT_DOUBLE_EQ(f.panels[0].series[2].y.front(), 1.2 * (500 + 10 * std::sin(20.0)));
  EXPECT_DOUBLE_EQ(f.panels[0].series[3].y.front(), 144 + 0.1 * 40);  // the "physics" column given
  ASSERT_EQ(f.panels[2].series.size(), 2u);  // fuel: one series per run, no physics
  EXPECT_EQ(f.panels[2].series[1].label, "EMPC-D");
  ASSERT_EQ(f.panels[1].ref_lines.size(), 1u);
  EXPECT_NO_THROW(plot::render(f));
  // Without the optional columns: NOx and soot only; a missing column is named.
  cols.w_inj.clear(), cols.chi_egr.clear();
  EXPECT_EQ(event_figure("x", runs, cols, std::nullopt, kpi::Window{20, 23}).panels.size(), 2u);
  cols.nn_NOx = "nope";
  EXPECT_THROW(event_figure("x", runs, cols, std::nullopt, kpi::Window{20, 23}), std::exception);
}
