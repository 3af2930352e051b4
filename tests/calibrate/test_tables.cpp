// The table library on hand-made tables: interpolation against hand values, the inverse torque map,
// power-curve speeds against closed forms, file round trips and file:line errors.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/test_support/scratch.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::calibrate;

namespace {

// A file name in this binary's scratch folder (removed at exit).
fs::path temp_file(const std::string& name) {
  static const dieselmpc::test_support::Scratch scratch("dmpc_calib_tables");
  return scratch / name;
}

void write(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

// Expects a TableError whose message contains `where` (e.g. "file.csv:7:").
template <class F>
void expect_error_at(F f, const std::string& where, const std::string& what = "") {
  try {
    f();
    ADD_FAILURE() << "no error, expected one at " << where;
  } catch (const TableError& e) {
    EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
    if (!what.empty()) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
}

FullLoadPoint fl_point(double n, double m, double w, double mot) {
  FullLoadPoint p{};
  p.N_e_rpm = n;
  p.M_max_Nm = m;
  p.w_inj_mg = w;
  p.u_vgt_pct = 50;
  p.lambda_O = 1.4;
  p.p_em_kPa = 200;
  p.n_t_rpm = 80000;
  p.p_im_kPa = 200;
  p.M_motoring_Nm = mot;
  p.active_limits = kLimitSmoke;
  return p;
}

}  // namespace

TEST(CalibrationTables, Grid2DBilinearAndClamped) {
  // v = 1 + 2x + 3y + 4xy is reproduced exactly by bilinear interpolation
  const std::vector<double> x{0, 1, 3}, y{0, 2};
  std::vector<double> v;
  for (double a : x)
    for (double b : y) v.push_back(1 + 2 * a + 3 * b + 4 * a * b);
  const Grid2D g(x, y, v);
  EXPECT_DOUBLE_EQ(g(0.5, 1.0), 1 + 1 + 3 + 2);
  EXPECT_DOUBLE_EQ(g(2.0, 0.5), 1 + 4 + 1.5 + 4);
  // clamped at the edges: no extrapolation
  EXPECT_DOUBLE_EQ(g(-5, -5), 1);
  EXPECT_DOUBLE_EQ(g(10, 10), g(3, 2));
  EXPECT_THROW(Grid2D({0, 0}, {0, 1}, {1, 2, 3, 4}), TableError);
  EXPECT_THROW(Grid2D({0, 1}, {0, 1}, {1, 2, 3}), TableError);
}

TEST(CalibrationTables, FullLoadPowerSpeedsAgainstClosedForm) {
  // Torque falls linearly from 2000 N.m at 1000 rpm to 1000 N.m at 2000 rpm: P ~ N (3000 - N), maximum at
  // 1500 rpm (inside the segment), P_max = 1500 * 1500 * 2 pi / 60 W.
  const FullLoadCurve c({fl_point(1000, 2000, 250, -100), fl_point(2000, 1000, 200, -300)});
  EXPECT_NEAR(c.N_e_Pmax_rpm(), 1500.0, 1e-9);
  const double pmax = 1500.0 * 1500.0 * 2 * std::numbers::pi / 60 * 1e-3;
  EXPECT_NEAR(c.P_max_kW(), pmax, 1e-9);
  EXPECT_DOUBLE_EQ(c.M_max_Nm(1250), 1750);
  EXPECT_DOUBLE_EQ(c.M_max_Nm(100), 2000);    // clamped
  EXPECT_DOUBLE_EQ(c.motoring_torque_Nm(1500), -200);
  EXPECT_DOUBLE_EQ(c.fuel_max_mg(1500), 225);
  // N (3000 - N) = f * 1500^2  ->  N = 1500 (1 -/+ sqrt(1 - f))
  for (double f : {0.9, 0.95, 0.99}) {  // crossings inside the range (P(1000) = P(2000) = 0.889 P_max)
    EXPECT_NEAR(c.lowest_speed_at_power_rpm(f), 1500 * (1 - std::sqrt(1 - f)), 1e-6) << f;
    EXPECT_NEAR(c.highest_speed_at_power_rpm(f), 1500 * (1 + std::sqrt(1 - f)), 1e-6) << f;
  }
  // the range edge when the power there is above the fraction
  EXPECT_DOUBLE_EQ(c.lowest_speed_at_power_rpm(0.5), 1000);
  EXPECT_EQ(c.N_e_Mmax_rpm(), 1000);
  EXPECT_THROW(FullLoadCurve({fl_point(1000, 2000, 250, -100), fl_point(900, 1000, 200, -300)}), TableError);
  EXPECT_THROW(FullLoadCurve({fl_point(1000, 2000, 250, -100), fl_point(2000, -400, 200, -300)}), TableError);
}

TEST(CalibrationTables, FullLoadFileRoundTripAndErrors) {
  TableHeader h;
  h.title = "test curve";
  h.command = "dieselmpc calibrate --test";
  h.version = "9.9";
  h.entries = {{"lambda_min", "1.3"}};
  auto p2 = fl_point(1500, 1800.123456789, 240.5, -150.25);
  p2.active_limits = kLimitPem | kLimitTurbo;
  const FullLoadCurve c({fl_point(1000, 2000, 250, -100), p2, fl_point(2000, 1500, 230, -300)}, h);
  const fs::path f = temp_file("fl.csv");
  c.save(f);
  const FullLoadCurve r = FullLoadCurve::load(f);
  ASSERT_EQ(r.points().size(), 3u);
  EXPECT_NEAR(r.points()[1].M_max_Nm, 1800.123456789, 1e-6);  // 10 significant digits
  EXPECT_EQ(r.points()[1].active_limits, kLimitPem | kLimitTurbo);
  EXPECT_EQ(limits_to_string(r.points()[1].active_limits), "p_em+n_t");
  EXPECT_EQ(r.header().get("active_limits bits").find("32"), std::string::npos);  // named only where it occurs
  {  // a plant-capped point (bit 32) round-trips and names the bit in the header
    auto capped = c.points();
    capped[0].active_limits = kLimitPlant;
    FullLoadCurve(capped, h).save(f);
    const FullLoadCurve rc = FullLoadCurve::load(f);
    EXPECT_EQ(rc.points()[0].active_limits, kLimitPlant);
    EXPECT_EQ(limits_to_string(rc.points()[0].active_limits), "plant");
    EXPECT_NE(rc.header().get("active_limits bits").find("32 the plant's own fuel cap"), std::string::npos);
  }
  EXPECT_EQ(r.header().command, "dieselmpc calibrate --test");
  EXPECT_EQ(r.header().version, "9.9");
  EXPECT_EQ(r.header().title, "test curve");
  EXPECT_EQ(r.header().get("lambda_min"), "1.3");
  EXPECT_NEAR(r.P_max_kW(), c.P_max_kW(), 1e-6);
  // saving a loaded curve again keeps one copy of each header line
  const fs::path f2 = temp_file("fl2.csv");
  r.save(f2);
  const FullLoadCurve r2 = FullLoadCurve::load(f2);
  EXPECT_EQ(r2.header().entries.size(), r.header().entries.size());

  // malformed copies: the error names file and line
  std::ifstream in(f);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  std::size_t first_row = 0;
  while (lines[first_row].rfind("rpm,", 0) != 0) ++first_row;
  ++first_row;  // 0-based index of the first data row; its line number is first_row + 1
  auto variant = [&](std::size_t idx, const std::string& repl) {
    std::string t;
    for (std::size_t i = 0; i < lines.size(); ++i) t += (i == idx ? repl : lines[i]) + "\n";
    return t;
  };
  const fs::path bad = temp_file("fl_bad.csv");
  const std::string name = bad.string();
  write(bad, variant(first_row + 1, "1500,abc,240,0,50,1.4,200,80000,200,0,-150,2"));
  expect_error_at([&] { FullLoadCurve::load(bad); }, name + ":" + std::to_string(first_row + 2));
  write(bad, variant(first_row + 2, "1400,1500,230,0,50,1.4,200,80000,200,0,-300,1"));
  expect_error_at([&] { FullLoadCurve::load(bad); }, name + ":" + std::to_string(first_row + 3), "increasing");
  write(bad, variant(first_row, "1000,2000,250,0,50,1.4,200,80000,200,0,-100,3.5"));
  expect_error_at([&] { FullLoadCurve::load(bad); }, name + ":" + std::to_string(first_row + 1), "active_limits");
  write(bad, variant(first_row, "1000,2000,250,0,50,1.4,200,80000,200,0,-100,64"));
  expect_error_at([&] { FullLoadCurve::load(bad); }, name + ":" + std::to_string(first_row + 1), "0..63");
  write(bad, variant(first_row, "1000,2000,250,0,50,1.4,200,80000,200,0,2100,1"));
  expect_error_at([&] { FullLoadCurve::load(bad); }, name + ":" + std::to_string(first_row + 1), "M_motoring");
  write(bad, variant(1, "# no command here"));
  expect_error_at([&] { FullLoadCurve::load(bad); }, name + ":1", "command");
  write(bad, variant(first_row - 2, "N_e,M_max,w_inj,u_egr,u_vgt,lambda_O,p_em,n_t,p_im,chi_egr,M_mot,active_limits"));
  expect_error_at([&] { FullLoadCurve::load(bad); }, name, "M_motoring");
  expect_error_at([&] { FullLoadCurve::load(temp_file("missing.csv")); }, "missing.csv", "cannot open");
}

namespace {
// M = a(N) w - b(N): linear in fuel, so the map's inverse is exact on every row and in between.
TorqueFuelMap linear_map() {
  const std::vector<double> n{1000, 2000}, w{0, 50, 100, 250};
  std::vector<double> m;
  for (double s : n)
    for (double f : w) m.push_back((s == 1000 ? 9.0 : 8.0) * f - (s == 1000 ? 100.0 : 300.0));
  TableHeader h;
  h.command = "test";
  return TorqueFuelMap(Grid2D(n, w, m), {250, 200}, h);
}
}  // namespace

TEST(CalibrationTables, TorqueFuelInverseRoundTrips) {
  const TorqueFuelMap map = linear_map();
  for (double n : {1000.0, 1300.0, 1750.0, 2000.0})
    for (double w : {0.0, 3.0, 50.0, 77.7, 150.0}) {
      const double m = map.torque_Nm(n, w);
      EXPECT_NEAR(map.fuel_for_torque_mg(n, m), w, 1e-9) << n << " rpm, " << w << " mg";
    }
  // clamps: below the motoring torque 0 mg, above full load the full-load fuel (linear in speed)
  EXPECT_EQ(map.fuel_for_torque_mg(1500, -1000), 0.0);
  EXPECT_DOUBLE_EQ(map.fuel_max_mg(1500), 225.0);
  EXPECT_DOUBLE_EQ(map.fuel_for_torque_mg(1500, 1e6), 225.0);
  EXPECT_DOUBLE_EQ(map.fuel_for_torque_mg(3000, 1e6), 200.0);
  // monotone in torque
  double prev = -1;
  for (double m = -400; m <= 2500; m += 7.3) {
    const double w = map.fuel_for_torque_mg(1600, m);
    EXPECT_GE(w, prev);
    prev = w;
  }
  EXPECT_THROW(map.fuel_for_torque_mg(NAN, 100), TableError);
}

TEST(CalibrationTables, TorqueFuelFileRoundTripAndErrors) {
  const TorqueFuelMap map = linear_map();
  const fs::path f = temp_file("tm.csv");
  map.save(f);
  const TorqueFuelMap r = TorqueFuelMap::load(f);
  EXPECT_EQ(r.grid().values(), map.grid().values());
  EXPECT_EQ(r.fuel_max_mg_at_speed(), map.fuel_max_mg_at_speed());
  EXPECT_DOUBLE_EQ(r.fuel_for_torque_mg(1234, 500), map.fuel_for_torque_mg(1234, 500));

  // Line numbers: 2 header lines (title, command, version -> 3) + names + units, so data row k is line 6 + k.
  std::ifstream in(f);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines[5], "1000,0,-100,250");
  const fs::path bad = temp_file("tm_bad.csv");
  auto variant = [&](std::size_t idx, const std::string& repl) {
    std::string t;
    for (std::size_t i = 0; i < lines.size(); ++i) t += (i == idx ? repl : lines[i]) + "\n";
    write(bad, t);
  };
  variant(7, "1000,100,300,250");  // torque falls with fuel below full load (line 8)
  expect_error_at([&] { TorqueFuelMap::load(bad); }, bad.string() + ":8", "rise");
  variant(10, "2000,60,180,200");  // off the grid: w_inj 60 where 50 belongs (line 11)
  expect_error_at([&] { TorqueFuelMap::load(bad); }, bad.string() + ":11", "rectangular");
  variant(9, "2000,0,-300,210");  // two full-load fuels within one speed: the next row (line 11) differs
  expect_error_at([&] { TorqueFuelMap::load(bad); }, bad.string() + ":11", "w_inj_full_load");
  variant(8, "1000,250,nan,250");
  expect_error_at([&] { TorqueFuelMap::load(bad); }, bad.string() + ":9", "not finite");
  variant(8, "1000,250");
  expect_error_at([&] { TorqueFuelMap::load(bad); }, bad.string() + ":9");
}

TEST(CalibrationTables, BaselineRoundTripAndInterpolation) {
  const std::vector<double> n{800, 1600}, w{10, 110, 210};
  std::vector<BaselinePoint> pts;
  for (double s : n)
    for (double f : w) {
      BaselinePoint q{};
      q.u_egr_pct = 0.01 * s + 0.1 * f;  // bilinear functions are reproduced exactly
      q.u_vgt_pct = 90 - 0.2 * f;
      q.p_im_trg_kPa = 100 + 0.05 * s + 0.5 * f + 1e-3 * s * f / 10;
      q.chi_egr_trg_pct = 25 - 0.1 * f;
      q.full_load = f > 200;
      pts.push_back(q);
    }
  TableHeader h;
  h.command = "test";
  const BaselineCalibration b(n, w, pts, h);
  EXPECT_DOUBLE_EQ(b.u_egr_pct(1200, 60), 12 + 6);
  EXPECT_DOUBLE_EQ(b.u_vgt_pct(1200, 60), 78);
  EXPECT_NEAR(b.p_im_trg_kPa(1200, 60), 100 + 60 + 30 + 1e-3 * 1200 * 60 / 10, 1e-12);
  EXPECT_DOUBLE_EQ(b.chi_egr_trg_pct(0, 1000), 4);  // clamped corner
  const fs::path f = temp_file("bl.csv");
  b.save(f);
  const BaselineCalibration r = BaselineCalibration::load(f);
  EXPECT_EQ(r.N_e_axis_rpm(), n);
  EXPECT_EQ(r.w_inj_axis_mg(), w);
  for (std::size_t k = 0; k < pts.size(); ++k) {
    EXPECT_NEAR(r.points()[k].u_egr_pct, pts[k].u_egr_pct, 1e-8);
    EXPECT_NEAR(r.points()[k].p_im_trg_kPa, pts[k].p_im_trg_kPa, 1e-7);
    EXPECT_EQ(r.points()[k].full_load, pts[k].full_load);
  }
  std::ifstream in(f);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  const fs::path bad = temp_file("bl_bad.csv");
  auto variant = [&](std::size_t idx, const std::string& repl) {
    std::string t;
    for (std::size_t i = 0; i < lines.size(); ++i) t += (i == idx ? repl : lines[i]) + "\n";
    write(bad, t);
  };
  variant(6, "800,110,120,60,150,5,0,0,0,0,0,0,0,0");  // u_egr 120 %
  expect_error_at([&] { BaselineCalibration::load(bad); }, bad.string() + ":7", "u_egr");
  variant(9, "1600,110,0,60,150,5,0,0,0,0,0,0,0,2");
  expect_error_at([&] { BaselineCalibration::load(bad); }, bad.string() + ":10", "full_load");
  variant(10, "1500,110,10,60,150,5,0,0,0,0,0,0,0,0");
  expect_error_at([&] { BaselineCalibration::load(bad); }, bad.string() + ":11");
}
