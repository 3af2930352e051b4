// LPV table: interpolation (exact at grid points, bilinear, continuous, clamped) and the file format.
#include <gtest/gtest.h>

#include <limits>

#include <cstdio>
#include <functional>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "dieselmpc/lpv/lpv_file.hpp"
#include "dieselmpc/lpv/lpv_table.hpp"
#include "dieselmpc/hierarchicalmpc/reference/synthetic_lpv.hpp"

namespace dieselmpc::hierarchicalmpc {
namespace {

TEST(LpvTable, SpectralRadiusOfKnownMatrices) {
  Eigen::Matrix2d A;
  A << 0, -0.5, 0.5, 0;  // rotation-like, eigenvalues ±0.5i
  EXPECT_NEAR(spectral_radius(A), 0.5, 1e-15);
  A << 0.9, 1.0, 0, -0.95;
  EXPECT_NEAR(spectral_radius(A), 0.95, 1e-15);
}

TEST(LpvTable, ExactAtGridPoints) {
  const LpvTable t = reference::synthetic_table();
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j) {
      const auto e = t.emissions_at(t.speeds_rpm()[i], t.fuels_mg()[j]);
      const auto a = t.airpath_at(t.speeds_rpm()[i], t.fuels_mg()[j]);
      const LpvPoint& p = t.point(i, j);
      EXPECT_EQ(e.A, p.emissions.A);
      EXPECT_EQ(e.B, p.emissions.B);
      EXPECT_EQ(e.sigma_u, p.emissions.sigma_u);
      EXPECT_EQ(e.x_ss, p.emissions.x_ss);
      EXPECT_EQ(a.A, p.airpath.A);
      EXPECT_EQ(a.B, p.airpath.B);
      EXPECT_EQ(a.B_f, p.airpath.B_f);
      EXPECT_EQ(a.v_ss, p.airpath.v_ss);
      EXPECT_EQ(a.w_inj_ss_mg, t.fuels_mg()[j]);
    }
}

TEST(LpvTable, BilinearInsideACell) {
  const LpvTable t = reference::synthetic_table();
  // At (N0 + 0.25 ΔN, w0 + 0.6 Δw) the value is the bilinear blend of the four corners.
  const int i = 3, j = 6;
  const double N = t.speeds_rpm()[i] + 0.25 * (t.speeds_rpm()[i + 1] - t.speeds_rpm()[i]);
  const double w = t.fuels_mg()[j] + 0.6 * (t.fuels_mg()[j + 1] - t.fuels_mg()[j]);
  const auto e = t.emissions_at(N, w);
  const Eigen::Matrix<double, 2, 3> expect =
      0.75 * 0.4 * t.point(i, j).emissions.B + 0.75 * 0.6 * t.point(i, j + 1).emissions.B +
      0.25 * 0.4 * t.point(i + 1, j).emissions.B + 0.25 * 0.6 * t.point(i + 1, j + 1).emissions.B;
  EXPECT_LT((e.B - expect).cwiseAbs().maxCoeff(), 1e-14);
}

TEST(LpvTable, ContinuousAcrossCellEdgesAndClampedOutside) {
  const LpvTable t = reference::synthetic_table();
  const double eps = 1e-7;
  for (int i = 1; i + 1 < t.num_speeds(); ++i)
    for (double w : {15.0, 47.3, 101.0}) {
      const double N = t.speeds_rpm()[i];
      const auto lo = t.airpath_at(N - eps, w), hi = t.airpath_at(N + eps, w);
      EXPECT_LT((lo.A - hi.A).cwiseAbs().maxCoeff(), 1e-8);
      EXPECT_LT((lo.z_ss - hi.z_ss).cwiseAbs().maxCoeff(), 1e-6);
    }
  for (int j = 1; j + 1 < t.num_fuels(); ++j) {
    const double w = t.fuels_mg()[j];
    const auto lo = t.emissions_at(1333.0, w - eps), hi = t.emissions_at(1333.0, w + eps);
    EXPECT_LT((lo.B - hi.B).cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_LT((lo.x_ss - hi.x_ss).cwiseAbs().maxCoeff(), 1e-5);
  }
  // Outside the grid: the edge value.
  const auto edge = t.emissions_at(2400.0, 130.0), beyond = t.emissions_at(5000.0, 400.0);
  EXPECT_EQ(edge.A, beyond.A);
  EXPECT_EQ(edge.u_ss, beyond.u_ss);
  EXPECT_EQ(t.airpath_at(0.0, -5.0).w_inj_ss_mg, 10.0);
  const auto nan_rho = t.airpath_at(std::nan(""), 50.0);  // NaN clamps to the first point, never NaN out
  EXPECT_TRUE(nan_rho.A.allFinite());
}

TEST(LpvTable, FlagsUnstablePointsInTheTableAndTheFileSummary) {
  LpvTable t = reference::synthetic_table();
  EXPECT_TRUE(t.unstable_points().empty());
  t.point(4, 7).airpath.A << 1.02, 0.0, 0.0, 0.5;
  const auto bad = t.unstable_points();
  ASSERT_EQ(bad.size(), 1u);
  EXPECT_EQ(bad[0], std::make_pair(4, 7));
  std::stringstream ss;
  write_lpv_table(ss, t);
  EXPECT_NE(ss.str().find("#   4 7 1600 94 | "), std::string::npos);
  EXPECT_NE(ss.str().find("UNSTABLE"), std::string::npos);
  EXPECT_EQ(read_lpv_table(ss, "t").point(4, 7).fit.airpath_spectral_radius, 1.02);
}

TEST(LpvTable, RejectsBadGrids) {
  EXPECT_THROW(LpvTable({800, 800}, {10}), LpvError);
  EXPECT_THROW(LpvTable({}, {10}), LpvError);
  LpvTable t = reference::synthetic_table();
  t.point(2, 3).emissions.sigma_u[1] = 0.0;
  try {
    t.validate();
    FAIL() << "no error";
  } catch (const LpvError& e) {
    EXPECT_NE(std::string(e.what()).find("(2, 3)"), std::string::npos) << e.what();
  }
}

TEST(LpvFile, RoundTripIsExact) {
  const LpvTable t = reference::synthetic_table();
  std::stringstream ss;
  write_lpv_table(ss, t);
  const LpvTable r = read_lpv_table(ss, "memory");
  EXPECT_EQ(r.command, t.command);
  EXPECT_EQ(r.sample_time_emissions_s, 0.1);
  EXPECT_EQ(r.sample_time_airpath_s, 0.05);
  ASSERT_EQ(r.speeds_rpm(), t.speeds_rpm());
  ASSERT_EQ(r.fuels_mg(), t.fuels_mg());
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j) {
      const LpvPoint &a = t.point(i, j), &b = r.point(i, j);
      EXPECT_EQ(a.emissions.A, b.emissions.A);
      EXPECT_EQ(a.emissions.B, b.emissions.B);
      EXPECT_EQ(a.emissions.x_ss, b.emissions.x_ss);
      EXPECT_EQ(a.emissions.sigma_x, b.emissions.sigma_x);
      EXPECT_EQ(a.emissions.u_ss, b.emissions.u_ss);
      EXPECT_EQ(a.emissions.sigma_u, b.emissions.sigma_u);
      EXPECT_EQ(a.airpath.A, b.airpath.A);
      EXPECT_EQ(a.airpath.B, b.airpath.B);
      EXPECT_EQ(a.airpath.B_f, b.airpath.B_f);
      EXPECT_EQ(a.airpath.z_ss, b.airpath.z_ss);
      EXPECT_EQ(a.airpath.v_ss, b.airpath.v_ss);
      EXPECT_EQ(a.fit.emissions_rms, b.fit.emissions_rms);
      EXPECT_EQ(a.fit.airpath_rms, b.fit.airpath_rms);
      EXPECT_EQ(a.fit.emissions_spectral_radius, b.fit.emissions_spectral_radius);
    }
  // Through a real file as well.
  const std::string path = ::testing::TempDir() + "hmpc_lpv_roundtrip.txt";
  write_lpv_table_file(path, t);
  const LpvTable f = read_lpv_table_file(path);
  EXPECT_EQ(f.point(8, 10).airpath.B, t.point(8, 10).airpath.B);
  std::remove(path.c_str());
}

// Applies `edit` to the text of a valid file and expects an LpvError whose message matches `pattern`.
void expect_error(const std::function<std::string(std::string)>& edit, const std::string& pattern) {
  std::stringstream ss;
  write_lpv_table(ss, reference::synthetic_table());
  std::istringstream in(edit(ss.str()));
  try {
    read_lpv_table(in, "table.lpv");
    ADD_FAILURE() << "no error for pattern " << pattern;
  } catch (const LpvError& e) {
    EXPECT_TRUE(std::regex_search(e.what(), std::regex(pattern))) << "message: " << e.what() << "\npattern: " << pattern;
  }
}

std::string replace_first(std::string s, const std::string& from, const std::string& to) {
  const auto k = s.find(from);
  if (k == std::string::npos) ADD_FAILURE() << "test edit: '" << from << "' not in file";
  else s.replace(k, from.size(), to);
  return s;
}

TEST(LpvFile, MalformedFilesGiveFileAndLine) {
  expect_error([](std::string) { return std::string(); }, "^table.lpv:0: empty file");
  expect_error([](std::string s) { return replace_first(s, "dieselmpc-lpv 2", "something else"); }, "^table.lpv:1: not an LPV table");
  expect_error([](std::string s) { return replace_first(s, "dieselmpc-lpv 2", "dieselmpc-lpv 7"); }, "^table.lpv:1: unsupported format version 7 \\(this reader knows 1 to 3\\)");
  expect_error([](std::string s) { return replace_first(s, "sample_time_airpath_s 0.05", "sample_time_airpath_s -1"); }, "^table.lpv:[0-9]+: sample_time_airpath_s must be positive");
  expect_error([](std::string s) { return replace_first(s, "sample_time_airpath_s 0.05\n", ""); }, "lacks sample_time_airpath_s");
  expect_error([](std::string s) { return replace_first(s, "grid N_e_rpm 9 800 1000", "grid N_e_rpm 9 1000 1000"); }, "^table.lpv:[0-9]+: grid N_e_rpm is not strictly increasing");
  expect_error([](std::string s) { return replace_first(s, "grid w_inj_mg 11", "grid w_inj_mg 12"); }, "declares 12 values but lists 11");
  expect_error([](std::string s) { return replace_first(s, "grid w_inj_mg", "grid fuel"); }, "unknown grid axis 'fuel'");
  expect_error([](std::string s) { return replace_first(s, "point 0 1 N_e_rpm 800 w_inj_mg 22", "point 0 1 N_e_rpm 800 w_inj_mg 23"); }, "coordinates do not match the grid");
  expect_error([](std::string s) { return replace_first(s, "point 0 1 N_e_rpm", "point 0 0 N_e_rpm"); }, "point \\(0, 0\\) given twice");
  expect_error([](std::string s) { return replace_first(s, "point 0 1 N_e_rpm", "point 0 11 N_e_rpm"); }, "outside the 9 x 11 grid");
  expect_error([](std::string s) { return replace_first(s, "  emissions.A 0.55 0.03", "  emissions.A 0.55 x0.03"); }, "^table.lpv:[0-9]+: expected a number for emissions.A value 2, got 'x0.03'");
  expect_error([](std::string s) { return replace_first(s, "  emissions.A 0.55 0.03", "  emissions.A 0.55 nan"); }, "emissions.A value 2 is not finite");
  expect_error([](std::string s) { return replace_first(s, "  emissions.A 0.55 0.03", "  emissions.A 0.55"); }, "emissions.A needs 4 values, got 3");
  expect_error([](std::string s) { return replace_first(s, "  emissions.A 0.55 0.03", "  emissions.A 0.56 0.03"); }, "spectral radius .* does not match");
  expect_error([](std::string s) { return replace_first(s, "  airpath.B_f", "  airpath.Bf"); }, "unknown point entry 'airpath.Bf'");
  expect_error([](std::string s) { return replace_first(s, "  emissions.sigma_x 150", "  emissions.sigma_x -150"); }, "sigma_x and sigma_u must be positive");
  expect_error([](std::string s) { return s.substr(0, s.rfind("end\n")); }, "missing 'end'");
  expect_error([](std::string s) { return s.substr(0, s.rfind("point 8 10")); }, "point \\(8, 10\\) missing \\(98 of 99");
  expect_error([](std::string s) {
    const auto a = s.find("  airpath.v_ss");
    return s.erase(a, s.find('\n', a) - a + 1);
  }, "point \\(0, 0\\) from line [0-9]+ lacks airpath.v_ss");
  // Line numbers count comments and blank lines.
  expect_error([](std::string s) { return replace_first(s, "command", "\n# a comment\n\nbogus 1\ncommand"); }, "^table.lpv:8: unknown header key 'bogus'");
}

// Format 2: the emissions state map. Written and read back exactly; version 1 files (no map) still read, as linear
// states; a malformed map line is named by file and line.
LpvTable log_soot_table() {
  LpvTable t = reference::synthetic_table();
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j) t.point(i, j).emissions.state.log_offset = Eigen::Vector2d(0, 0.75);
  return t;
}

TEST(LpvFile, EmissionsStateMapRoundTrip) {
  std::stringstream ss;
  write_lpv_table(ss, log_soot_table());
  EXPECT_NE(ss.str().find("\nemissions_state NOx linear soot log 0.75\n"), std::string::npos) << ss.str().substr(0, 600);
  const LpvTable r = read_lpv_table(ss, "memory");
  for (int i = 0; i < r.num_speeds(); ++i)
    for (int j = 0; j < r.num_fuels(); ++j) {
      EXPECT_FALSE(r.point(i, j).emissions.state.is_log(0));
      EXPECT_EQ(r.point(i, j).emissions.state.log_offset[1], 0.75);
    }
  EXPECT_EQ(r.emissions_at(1333, 57).state.log_offset[1], 0.75);
  // A linear table says so explicitly.
  std::stringstream lin;
  write_lpv_table(lin, reference::synthetic_table());
  EXPECT_NE(lin.str().find("\nemissions_state NOx linear soot linear\n"), std::string::npos);
}

TEST(LpvFile, Version1FilesAreReadAsLinearStates) {
  std::stringstream ss;
  write_lpv_table(ss, reference::synthetic_table());
  std::string v1 = replace_first(ss.str(), "dieselmpc-lpv 2", "dieselmpc-lpv 1");
  v1 = replace_first(v1, "emissions_state NOx linear soot linear\n", "");
  std::istringstream in(v1);
  const LpvTable r = read_lpv_table(in, "old.lpv");
  EXPECT_TRUE(r.point(3, 4).emissions.state.linear());
  EXPECT_EQ(r.point(3, 4).emissions.A, reference::synthetic_table().point(3, 4).emissions.A);
}

TEST(LpvFile, MalformedEmissionsStateGivesFileAndLine) {
  const std::string line = "emissions_state NOx linear soot linear";
  auto with = [&](std::string replacement) {
    return [line, replacement](std::string s) { return replace_first(s, line, replacement); };
  };
  expect_error(with(""), "^table.lpv:[0-9]+: header lacks emissions_state \\(required from format 2\\)");
  expect_error([line](std::string s) { return replace_first(replace_first(s, "dieselmpc-lpv 2", "dieselmpc-lpv 1"), line, line); },
               "^table.lpv:6: emissions_state is a format 2 key \\(this file says format 1\\)");
  expect_error(with("emissions_state NOx linear soot log -1"), "^table.lpv:6: emissions_state: soot log offset must be positive, got -1");
  expect_error(with("emissions_state NOx linear soot log 0"), "^table.lpv:6: emissions_state: soot log offset must be positive");
  expect_error(with("emissions_state NOx linear soot log"), "^table.lpv:6: emissions_state: soot log needs its offset");
  expect_error(with("emissions_state NOx linear soot log nan"), "^table.lpv:6: emissions_state soot log offset is not finite");
  expect_error(with("emissions_state NOx linear soot cubic"), "^table.lpv:6: emissions_state: soot must be 'linear' or 'log OFFSET'");
  expect_error(with("emissions_state soot linear NOx linear"), "^table.lpv:6: emissions_state: expected 'NOx' at value 1");
  expect_error(with("emissions_state NOx linear soot linear extra"), "^table.lpv:6: emissions_state: unexpected 'extra'");
  expect_error([line](std::string s) { return replace_first(s, line, line + "\n" + line); }, "^table.lpv:7: emissions_state given twice");
}

TEST(LpvTable, OneStateMapPerTable) {
  LpvTable t = log_soot_table();
  t.point(4, 2).emissions.state.log_offset[1] = 0.5;
  try {
    t.validate();
    FAIL() << "no error";
  } catch (const LpvError& e) {
    EXPECT_NE(std::string(e.what()).find("(4, 2)"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("state map differs"), std::string::npos) << e.what();
  }
}

TEST(LpvTable, EmissionsStateIsTheTablesMap) {
  EXPECT_TRUE(LpvTable().emissions_state().linear());  // empty table: linear
  const LpvTable t = log_soot_table();
  EXPECT_TRUE(t.emissions_state() == t.point(0, 0).emissions.state);
  EXPECT_EQ(t.emissions_state().log_offset[1], 0.75);
  EXPECT_FALSE(t.emissions_state().is_log(0));
}

TEST(LpvTable, LogStateMapsBothWays) {
  EmissionsStateMap m;
  m.log_offset = Eigen::Vector2d(0, 2.0);
  EXPECT_EQ(m.to_state(0, 123.0), 123.0);
  EXPECT_DOUBLE_EQ(m.to_state(1, 3.0), std::log(5.0));
  EXPECT_DOUBLE_EQ(m.to_physical(1, std::log(5.0)), 3.0);
  EXPECT_DOUBLE_EQ(m.slope(1, std::log(5.0)), 5.0);  // d soot / d log(soot + 2) at soot 3
  EXPECT_EQ(m.to_state(1, -1.0), std::log(2.0));  // opacity below 0 counts as 0
}

TEST(LpvFile, MissingFileIsAClearError) {
  try {
    read_lpv_table_file("/nonexistent/dir/table.lpv");
    FAIL();
  } catch (const LpvError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/table.lpv"), std::string::npos);
  }
}

// Issue 18: `lpv_file` set to a device or a folder: a bounded read and a message.
TEST(LpvFile, DeviceOrFolderIsRefusedWithABoundedRead) {
  try {
    read_lpv_table_file("/dev/zero");
    FAIL() << "/dev/zero accepted";
  } catch (const LpvError& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/zero: more than"), std::string::npos) << e.what();
  }
  try {
    read_lpv_table_file("/tmp");
    FAIL() << "a folder accepted";
  } catch (const LpvError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
}

// Format 3 (session 10): the soot row's λ term, a curve soot(λ) in the header and λ_ss per point.
LpvTable lambda_table() {
  LpvTable t = reference::synthetic_table();
  auto c = std::make_shared<SootLambdaCurve>();
  c->lambda = {1.1, 1.3, 1.6, 2.0, 3.0, 6.0};
  c->soot_pct = {40, 25, 10, 4, 1, 0.1};
  t.soot_lambda = c;
  auto n = std::make_shared<SootLambdaCurve>();
  n->lambda = {-20, -5, 0, 5};
  n->soot_pct = {3.5, 1.4, 1.0, 0.9};
  t.nox_egr = n;
  for (int i = 0; i < t.num_speeds(); ++i)
    for (int j = 0; j < t.num_fuels(); ++j) t.point(i, j).emissions.lambda_ss = 1.4 + 0.1 * i + 0.05 * j;
  return t;
}

TEST(LpvFile, Format3RoundTripAndFormat2Unchanged) {
  std::stringstream ss;
  write_lpv_table(ss, lambda_table());
  EXPECT_EQ(ss.str().rfind("dieselmpc-lpv 3\n", 0), 0u);
  EXPECT_NE(ss.str().find("\nsoot_lambda_curve 6 1.1 1.3 1.6 2 3 6 40 25 10 4 1 0.1\n"), std::string::npos);
  const LpvTable r = read_lpv_table(ss, "memory");
  ASSERT_NE(r.soot_lambda, nullptr);
  EXPECT_EQ(*r.soot_lambda, *lambda_table().soot_lambda);
  EXPECT_NE(ss.str().find("\nnox_egr_curve 4 -20 -5 0 5 3.5 1.4 1 0.9\n"), std::string::npos);
  ASSERT_NE(r.nox_egr, nullptr);
  EXPECT_EQ(*r.nox_egr, *lambda_table().nox_egr);
  for (int i = 0; i < r.num_speeds(); ++i)
    for (int j = 0; j < r.num_fuels(); ++j) EXPECT_EQ(r.point(i, j).emissions.lambda_ss, lambda_table().point(i, j).emissions.lambda_ss);
  const EmissionsLpvModel m = r.emissions_at(1333, 57);
  EXPECT_TRUE(m.has_lambda_term());
  EXPECT_EQ(m.lambda_ss, r.lambda_ss_at(1333, 57));
  // Without the curve the writer keeps format 2 (the shipped tables before the term read and write as they did).
  std::stringstream two;
  write_lpv_table(two, reference::synthetic_table());
  EXPECT_EQ(two.str().rfind("dieselmpc-lpv 2\n", 0), 0u);
  EXPECT_EQ(two.str().find("lambda"), std::string::npos);
  EXPECT_FALSE(read_lpv_table(two, "two").emissions_at(1333, 57).has_lambda_term());
}

TEST(LpvFile, MalformedFormat3GivesFileAndLine) {
  auto expect = [](const std::function<std::string(std::string)>& edit, const std::string& pattern) {
    std::stringstream ss;
    write_lpv_table(ss, lambda_table());
    std::istringstream in(edit(ss.str()));
    try {
      read_lpv_table(in, "t3.lpv");
      ADD_FAILURE() << "no error for pattern " << pattern;
    } catch (const LpvError& e) {
      EXPECT_TRUE(std::regex_search(e.what(), std::regex(pattern))) << "message: " << e.what() << "\npattern: " << pattern;
    }
  };
  const std::string curve = "soot_lambda_curve 6 1.1 1.3 1.6 2 3 6 40 25 10 4 1 0.1";
  expect([&](std::string s) { return replace_first(s, curve + "\n", ""); }, "^t3.lpv:[0-9]+: header lacks soot_lambda_curve \\(required in format 3\\)");
  expect([&](std::string s) { return replace_first(s, "dieselmpc-lpv 3", "dieselmpc-lpv 2"); }, "^t3.lpv:[0-9]+: soot_lambda_curve is a format 3 key \\(this file says format 2\\)");
  expect([&](std::string s) { return replace_first(s, curve, "soot_lambda_curve 6 1.1 1.3 1.6 2 3 6 40 25 10 4 1"); }, "declares 6 knots \\(at least 2\\) but lists 11 values");
  expect([&](std::string s) { return replace_first(s, curve, "soot_lambda_curve 6 1.1 1.3 1.3 2 3 6 40 25 10 4 1 0.1"); }, "lambda is not strictly increasing at knot 2");
  expect([&](std::string s) { return replace_first(s, curve, "soot_lambda_curve 6 -1 1.3 1.6 2 3 6 40 25 10 4 1 0.1"); }, "soot_lambda_curve lambda 0 must be positive");
  expect([&](std::string s) { return replace_first(s, curve, curve + "\n" + curve); }, "soot_lambda_curve given twice");
  const std::string nox = "nox_egr_curve 4 -20 -5 0 5 3.5 1.4 1 0.9";
  expect([&](std::string s) { return replace_first(s, nox, "nox_egr_curve 4 -20 -5 -5 5 3.5 1.4 1 0.9"); }, "nox_egr_curve deviation is not strictly increasing at knot 2");
  expect([&](std::string s) { return replace_first(s, nox, "nox_egr_curve 4 -20 -5 0 5 3.5 1.4 1"); }, "nox_egr_curve declares 4 knots \\(at least 2\\) but lists 7 values");
  expect([&](std::string s) { return replace_first(s, nox, nox + "\n" + nox); }, "nox_egr_curve given twice");
  expect([&](std::string s) { return replace_first(replace_first(s, curve + "\n", ""), "dieselmpc-lpv 3", "dieselmpc-lpv 2"); },
         "nox_egr_curve is a format 3 key \\(this file says format 2\\)");
  expect([](std::string s) {
    const auto a = s.find("  emissions.lambda_ss");
    return s.erase(a, s.find('\n', a) - a + 1);
  }, "point \\(0, 0\\) from line [0-9]+ lacks emissions.lambda_ss \\(required in format 3\\)");
  expect([](std::string s) {
    const auto a = s.find("  emissions.lambda_ss");
    return s.replace(a, s.find('\n', a) - a, "  emissions.lambda_ss -0.5");
  }, "^t3.lpv: LPV point \\(0, 0\\).*lambda_ss must be finite and above twice the EGR fraction");
  // A format-2 file does not take the per-point entry.
  std::stringstream two;
  write_lpv_table(two, reference::synthetic_table());
  std::istringstream in(replace_first(two.str(), "  emissions.spectral_radius", "  emissions.lambda_ss 1.5\n  emissions.spectral_radius"));
  try {
    read_lpv_table(in, "t2.lpv");
    ADD_FAILURE() << "format 2 with lambda_ss accepted";
  } catch (const LpvError& e) {
    EXPECT_NE(std::string(e.what()).find("emissions.lambda_ss is a format 3 entry (this file says format 2)"), std::string::npos) << e.what();
  }
}

// λ̂ against an independent solution of the same relations: λ_O = λ_air (1 − χ/λ_O) by fixed-point iteration (not the
// quadratic's root), λ_air by speed-density from the point; exact at the point's steady state; the gradients
// against central differences.
TEST(LpvLambda, EstimateSolvesTheOxygenBalanceAndItsGradientIsTheDerivative) {
  EmissionsLpvModel m;
  m.lambda_ss = 1.8;
  m.u_ss << 180.0, 15.0, 120.0;
  m.soot_lambda = lambda_table().soot_lambda;
  EXPECT_NEAR(lambda_estimate(m, m.u_ss), 1.8, 1e-12);
  for (const Eigen::Vector3d& u : {Eigen::Vector3d(150, 5, 130), Eigen::Vector3d(200, 25, 90), Eigen::Vector3d(120, 0, 120)}) {
    const double chi_ss = 0.15, chi = u[1] / 100;
    const double la_ss = 1.8 / (1 - chi_ss / 1.8);  // λ_O = λ_air (1 − χ/λ_O) at the point
    const double la = la_ss * (u[0] / 180.0) * (120.0 / u[2]);
    double l = la;
    for (int it = 0; it < 200; ++it) l = la * (1 - chi / l);
    EXPECT_NEAR(lambda_estimate(m, u), l, 1e-10) << u.transpose();
    Eigen::Vector3d g;
    lambda_estimate(m, u, &g);
    for (int c = 0; c < 3; ++c) {
      Eigen::Vector3d up = u, dn = u;
      const double h = 1e-4 * std::max(1.0, std::abs(u[c]));
      up[c] += h;
      dn[c] -= h;
      if (c == 1 && u[1] == 0) continue;  // at the EGR rate's end the estimate has no gradient (one-sided)
      EXPECT_NEAR(g[c], (lambda_estimate(m, up) - lambda_estimate(m, dn)) / (2 * h), 1e-7) << "u " << u.transpose() << " c " << c;
    }
    Eigen::Vector3d dh;
    const double hterm = soot_lambda_term(m, u, &dh);
    EXPECT_NEAR(hterm, m.soot_lambda->at(l) - m.soot_lambda->at(1.8), 1e-9);
    EXPECT_NEAR(dh[0], m.soot_lambda->slope(l) * g[0], 1e-12);
  }
}

// The curve: piecewise linear through its knots, constant beyond them; the slope the segment's.
TEST(LpvLambda, CurveInterpolatesItsKnots) {
  const LpvTable t = lambda_table();
  const SootLambdaCurve& c = *t.soot_lambda;
  EXPECT_EQ(c.at(1.3), 25);
  EXPECT_NEAR(c.at(1.45), 17.5, 1e-12);
  EXPECT_EQ(c.at(0.5), 40);
  EXPECT_EQ(c.at(9), 0.1);
  EXPECT_NEAR(c.slope(1.45), -50, 1e-9);
  EXPECT_EQ(c.slope(9), 0);
}

// A NaN abscissa (a missing measurement) or a non-finite airpath gives NaN, not the first knot's value nor a read past
// the knots; λ_ss at or below twice the EGR fraction is refused (the estimate's root is λ_ss only above it).
TEST(LpvLambda, NonFiniteInputsGiveNaN) {
  const LpvTable t = lambda_table();
  const SootLambdaCurve& c = *t.soot_lambda;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(c.at(nan)));
  EXPECT_TRUE(std::isnan(c.slope(nan)));
  const EmissionsLpvModel m = t.emissions_at(1333, 57);
  for (int i = 0; i < 3; ++i)
    for (const double bad : {nan, std::numeric_limits<double>::infinity()}) {
      Eigen::Vector3d u = m.u_ss, g;
      u[i] = bad;
      EXPECT_TRUE(std::isnan(lambda_estimate(m, u, &g))) << i;
      EXPECT_TRUE(g.array().isNaN().all()) << i;
      EXPECT_TRUE(std::isnan(soot_lambda_term(m, u))) << i;
      EXPECT_TRUE(std::isnan(emissions_output(m, m.x_ss, u)[1])) << i;
    }
  EmissionsLpvModel low = m;
  low.u_ss[1] = 40;     // χ_ss = 0.4
  low.lambda_ss = 0.7;  // between χ_ss and 2 χ_ss: the quadratic's larger root is not λ_ss
  EXPECT_GT(std::abs(lambda_estimate(low, low.u_ss) - 0.7), 0.1);
  LpvTable bad = lambda_table();
  bad.point(0, 0).emissions.u_ss[1] = 40;
  bad.point(0, 0).emissions.lambda_ss = 0.7;
  EXPECT_THROW(bad.validate(), LpvError);
}

// The output's terms: soot is the state's plus h, NOx the state's plus the EGR term; the state equation is the linear
// model's (the state steps the same with and without the terms).
TEST(LpvLambda, OutputAddsTheTermToSootOnly) {
  const LpvTable t = lambda_table();
  const EmissionsLpvModel m = t.emissions_at(1333, 57);
  EmissionsLpvModel lin = m;
  lin.soot_lambda = nullptr;
  const Eigen::Vector3d u = m.u_ss + Eigen::Vector3d(-0.5, 0.4, 0.3).cwiseProduct(m.sigma_u);
  const Eigen::Vector3d u_air(m.u_ss[0] - 20, m.u_ss[1] - 3, m.u_ss[2]);
  const Eigen::Vector2d x(m.x_ss[0] + 3, m.x_ss[1] + 0.2);
  EXPECT_EQ(emissions_step(m, x, u), emissions_step(lin, x, u));
  const double h = soot_lambda_term(m, u_air);
  EXPECT_GT(h, 1.0);  // 20 kPa and 3 points below the point: λ falls, soot rises
  // The NOx row's EGR term: NOx_ss (r(chi − chi_ss) − r(0)), here r(−3) = 1 + 0.4·3/5 (between the knots −5 and 0).
  const double nox_term = m.x_ss[0] * (1.0 + 0.4 * 3.0 / 5.0 - 1.0);
  EXPECT_NEAR(nox_egr_term(m, u_air), nox_term, 1e-9 * m.x_ss[0]);
  const Eigen::Vector2d y = emissions_output(m, x, u_air);
  EXPECT_NEAR(y[0], x[0] + nox_term, 1e-9 * m.x_ss[0]);
  EXPECT_EQ(y[1], x[1] + h);
  lin.nox_egr = nullptr;
  EXPECT_EQ(emissions_output(lin, x, u_air), x);
  EXPECT_NEAR(soot_lambda_term(m, m.u_ss), 0.0, 1e-12);  // at the point's steady state the term vanishes
}

}  // namespace
}  // namespace dieselmpc::hierarchicalmpc
