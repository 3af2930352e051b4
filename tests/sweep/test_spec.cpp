// Sweep specs: errors name file and line; grid, list and Latin-hypercube expansion; run ids stable and
// unique. The hypercube is checked against its definition (one point per stratum of every parameter),
// not against numbers of our own implementation.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "dieselmpc/sweep/spec.hpp"

using namespace dieselmpc::sweep;
namespace fs = std::filesystem;

namespace {

const fs::path kFile = "/specs/test.sweep";

Spec parse(const std::string& body) { return parse_spec("dieselmpc-sweep 1\n" + body, kFile); }

std::string base() { return "system = loop.ssd\ntuning = t/empc_c.ssv\nscenarios = step_ramp\n"; }

std::string error_of(const std::string& text) {
  try {
    (void)parse_spec(text, kFile);
  } catch (const SweepError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(SweepSpec, PathsAreRelativeToTheSpecAndDefaultsHold) {
  const Spec s = parse(base() + "param mpc.eta = list 0.001 0.01\n");
  EXPECT_EQ(s.system, fs::path("/specs/loop.ssd"));
  EXPECT_EQ(s.tuning, fs::path("/specs/t/empc_c.ssv"));
  EXPECT_EQ(s.reference_dir, fs::path("/specs/t"));
  EXPECT_EQ(s.design, Design::Grid);
  EXPECT_EQ(s.pareto_x, "cumulative_NOx_ppm_s");
  EXPECT_EQ(s.pareto_y, "average_soot_pct");
  EXPECT_TRUE(s.outputs.empty());
}

TEST(SweepSpec, ErrorsNameFileAndLine) {
  EXPECT_NE(error_of("dieselmpc-sweep 2\n").find("test.sweep:1: spec format version 2"), std::string::npos);
  EXPECT_NE(error_of("system = x\n").find("test.sweep:1: the first line must be 'dieselmpc-sweep 1'"), std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n# c\nsytem = a.ssd\n").find("test.sweep:3: unknown key 'sytem'"), std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "param mpc.eta = list 1 x\n").find("test.sweep:5: mpc.eta: 'x' is not a finite number"),
            std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "param eta = list 1\n").find("test.sweep:5: parameter 'eta': write it as component.variable"),
            std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "param mpc.eta = list 1\nparam mpc.eta = list 2\n").find("test.sweep:6: parameter 'mpc.eta' swept twice (first at /specs/test.sweep:5)"),
            std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "scenarios = nedc\n").find("'scenarios' given twice"), std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\nsystem = a\ntuning = b\nscenarios = nedc\n").find("test.sweep:4: unknown scenario 'nedc'"),
            std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "param mpc.eta = range 1 2\n").find("test.sweep:5: mpc.eta: 'range' is for design lhs"),
            std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "design = lhs\nsamples = 4\nparam mpc.eta = range 2 1\n").find("test.sweep:7: mpc.eta: range needs LO < HI"),
            std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "design = lhs\nsamples = 4\nparam mpc.eta = range 1 2\n").find("needs 'design_seed"),
            std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "param mpc.eta = list 1\nseeds = 1, 2\n").find("'seeds' given without 'seed_parameter'"),
            std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "design = list\nparam mpc.eta = list 1 2\nparam mpc.zeta = list 1 2 3\n").find("test.sweep:7: mpc.zeta: design list pairs"),
            std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base()).find("nothing to run"), std::string::npos);
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "param mpc.eta = list 1\nconstraint = torque > 3\n").find("'KPI <= VALUE' expected"),
            std::string::npos);
}

TEST(SweepSpec, GridIsEveryCombinationLastParameterFastest) {
  const Spec s = parse(base() + "param mpc.eta = list 0.001 0.01\nparam mpc.zeta = linspace 10 30 3\n");
  const auto pts = design_points(s);
  ASSERT_EQ(pts.size(), 6u);
  const std::vector<std::vector<double>> want{{0.001, 10}, {0.001, 20}, {0.001, 30}, {0.01, 10}, {0.01, 20}, {0.01, 30}};
  EXPECT_EQ(pts, want);
}

TEST(SweepSpec, LogspaceEndsExactlyOnItsBounds) {
  const Spec s = parse(base() + "param mpc.eta = logspace 0.001 0.1 3\n");
  const auto pts = design_points(s);
  ASSERT_EQ(pts.size(), 3u);
  EXPECT_EQ(pts[0][0], 0.001);
  EXPECT_NEAR(pts[1][0], 0.01, 1e-15);
  EXPECT_EQ(pts[2][0], 0.1);
}

TEST(SweepSpec, ListDesignPairsTheIthValues) {
  const Spec s = parse(base() + "design = list\nparam mpc.eta = list 1 2 3\nparam mpc.zeta = list 7 8 9\n");
  const std::vector<std::vector<double>> want{{1, 7}, {2, 8}, {3, 9}};
  EXPECT_EQ(design_points(s), want);
}

TEST(SweepSpec, LatinHypercubeHasOnePointInEveryStratumOfEveryParameter) {
  const std::size_t n = 37;
  const Spec s = parse(base() + "design = lhs\nsamples = 37\ndesign_seed = 5\nparam mpc.eta = range 0.0001 0.1 log\n"
                                "param mpc.zeta = range -3 9\nparam plant.k = range 0 1\n");
  const auto pts = design_points(s);
  ASSERT_EQ(pts.size(), n);
  for (std::size_t j = 0; j < 3; ++j) {
    std::vector<int> hits(n, 0);
    for (const auto& p : pts) {
      double u;
      if (j == 0) u = (std::log(p[j]) - std::log(0.0001)) / (std::log(0.1) - std::log(0.0001));
      else if (j == 1) u = (p[j] + 3) / 12;
      else u = p[j];
      ASSERT_GE(u, 0.0);
      ASSERT_LT(u, 1.0);
      ++hits[static_cast<std::size_t>(u * n)];
    }
    for (std::size_t k = 0; k < n; ++k) EXPECT_EQ(hits[k], 1) << "parameter " << j << ", stratum " << k;
  }
  // Seeded: the same seed gives the same design, another seed another one.
  EXPECT_EQ(design_points(parse_spec(s.text, kFile)), pts);
  std::string other = s.text;
  other.replace(other.find("design_seed = 5"), 15, "design_seed = 6");
  EXPECT_NE(design_points(parse_spec(other, kFile)), pts);
  // The strata are paired at random, not on the diagonal.
  bool diagonal = true;
  for (const auto& p : pts) diagonal = diagonal && static_cast<int>((p[1] + 3) / 12 * n) == static_cast<int>(p[2] * n);
  EXPECT_FALSE(diagonal);
}

TEST(SweepSpec, RunIdsAreUniqueAndDependOnTheRunNotItsPlaceInTheSpec) {
  const std::string refs = "references = baseline, empc_b\n";
  const Spec a = parse("system = l.ssd\ntuning = t.ssv\nscenarios = step_ramp, whtc\nseeds = 1, 2\nseed_parameter = physics.seed\n"
                       "param mpc.eta = list 0.001 0.01\nparam mpc.zeta = list 10 100\n" + refs);
  const auto runs = expand(a);
  ASSERT_EQ(runs.size(), 4u * 2 * 2 + 2u * 2 * 2);
  std::set<std::string> ids;
  for (const auto& r : runs) ids.insert(r.id);
  EXPECT_EQ(ids.size(), runs.size());
  EXPECT_EQ(runs.back().id, "whtc-empc_b-s2");
  EXPECT_EQ(runs.front().id.rfind("step_ramp-sweep-s1-", 0), 0u) << runs.front().id;
  // Parameters in the other order, scenarios reversed: the same runs keep their ids.
  const Spec b = parse("system = l.ssd\ntuning = t.ssv\nscenarios = whtc, step_ramp\nseeds = 2, 1\nseed_parameter = physics.seed\n"
                       "param mpc.zeta = list 100 10\nparam mpc.eta = list 0.01 0.001\n" + refs);
  std::set<std::string> ids_b;
  for (const auto& r : expand(b)) ids_b.insert(r.id);
  EXPECT_EQ(ids, ids_b);
}

TEST(SweepSpec, ARepeatedValueIsAnError) {
  EXPECT_THROW((void)expand(parse(base() + "param mpc.eta = list 1 1\n")), SweepError);
}

TEST(SweepSpec, TheShippedSpecParses) {
  const Spec s = load_spec(fs::path(DMPC_TEST_SOURCE_DIR) / "resources/sweeps/empc_weights.sweep");
  EXPECT_EQ(s.design, Design::LatinHypercube);
  EXPECT_EQ(expand(s).size(), s.samples + s.references.size());
  EXPECT_TRUE(fs::is_regular_file(s.system)) << s.system;
  EXPECT_TRUE(fs::is_regular_file(s.tuning)) << s.tuning;
}

TEST(SweepSpec, FileValuedParametersAreSetAsAbsolutePaths) {
  const Spec s = parse(base() + "param plant.parameter_file = files plants/nominal.txt /abs/hot.txt\nparam mpc.eta = list 1 2\n");
  ASSERT_EQ(s.parameters[0].texts, (std::vector<std::string>{"/specs/plants/nominal.txt", "/abs/hot.txt"}));
  const auto runs = expand(s);
  ASSERT_EQ(runs.size(), 4u);
  EXPECT_EQ(runs[0].values[0].second, "/specs/plants/nominal.txt");
  EXPECT_EQ(runs[0].values[1].second, "1");
  EXPECT_EQ(runs[3].values[0].second, "/abs/hot.txt");
  EXPECT_NE(error_of("dieselmpc-sweep 1\n" + base() + "design = lhs\nsamples = 2\ndesign_seed = 1\nparam plant.parameter_file = files a b\n")
                .find("design lhs samples ranges"),
            std::string::npos);
}
