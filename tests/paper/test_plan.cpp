// The plan: lists, tunings, FMUs and the system's signals are checked before anything runs.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <fstream>

#include "dieselmpc/paper/plan.hpp"
#include "dieselmpc/paper/run.hpp"
#include "paper_testkit.hpp"

using namespace dieselmpc;
using namespace paper_test;
using paper::PaperError;

namespace {

// Runs f, which must throw PaperError or another std::exception whose message holds every needle.
template <class F>
void expect_error(F f, const std::vector<std::string>& needles) {
  try {
    f();
    ADD_FAILURE() << "no error";
  } catch (const std::exception& e) {
    for (const auto& n : needles) EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << "'" << n << "' not in: " << e.what();
  }
}

void copy_tunings(const fs::path& to) {
  fs::create_directories(to);
  for (const auto& e : fs::directory_iterator(fs::path(DMPC_TEST_SOURCE_DIR) / "resources/hierarchicalmpc"))
    if (e.path().extension() == ".ssv") fs::copy_file(e.path(), to / e.path().filename());
}

void replace_in(const fs::path& file, const std::string& from, const std::string& to) {
  std::string s = read_text(file);
  const auto i = s.find(from);
  ASSERT_NE(i, std::string::npos) << from << " not in " << file;
  s.replace(i, from.size(), to);
  std::ofstream(file, std::ios::binary) << s;
}

}  // namespace

TEST(Plan, ScenarioAndTuningLists) {
  EXPECT_EQ(paper::parse_scenarios("step_ramp, whtc,FTP"),
            (std::vector<study::Scenario>{study::Scenario::StepRamp, study::Scenario::Whtc, study::Scenario::Ftp}));
  EXPECT_EQ(paper::parse_scenarios("step-ramp"), std::vector<study::Scenario>{study::Scenario::StepRamp});
  EXPECT_EQ(paper::parse_tunings("baseline,empc_c"), (std::vector<study::Tuning>{study::Tuning::Baseline, study::Tuning::C}));
  expect_error([] { paper::parse_tunings("baseline,empc_x"); }, {"unknown tuning 'empc_x'", "known: baseline, empc_a"});
  expect_error([] { paper::parse_scenarios("nedc"); }, {"unknown scenario 'nedc'", "step_ramp, ftp, whtc"});
  expect_error([] { paper::parse_tunings("empc_b,empc_b"); }, {"'empc_b' given twice"});
  expect_error([] { paper::parse_tunings(" , "); }, {"no tuning given"});
}

TEST(Plan, ShippedStudyPlan) {
  Scratch s;
  auto o = shipped_options(s.path());
  o.duration_s = 60;
  const paper::StudyPlan plan = paper::make_plan(o);
  EXPECT_EQ(plan.step_s, 0.05);  // the .ssd's experiment annotation
  EXPECT_TRUE(plan.has_physics);
  ASSERT_EQ(plan.tunings.size(), 5u);
  EXPECT_EQ(plan.tunings[2].file.filename(), "empc_b.ssv");
  ASSERT_EQ(plan.scenarios.size(), 3u);
  // Warm-up as the paper, then the shortened 60 s.
  EXPECT_EQ(plan.scenario(study::Scenario::StepRamp).inputs.warmup_s, 30.0);
  EXPECT_DOUBLE_EQ(plan.scenario(study::Scenario::StepRamp).stop_s, 90.0);
  EXPECT_EQ(plan.scenario(study::Scenario::Whtc).inputs.warmup_s, 100.0);
  EXPECT_DOUBLE_EQ(plan.scenario(study::Scenario::Whtc).stop_s, 160.0);
  EXPECT_DOUBLE_EQ(plan.scenario(study::Scenario::Ftp).stop_s, 160.0);
  // The controller's own binding (baseline.ssv in the .ssd) is the driver's: no mpc parameter in the system.
  for (const auto& p : plan.system->parameters())
    EXPECT_NE(plan.system->components()[p.component].name, "mpc") << p.origin;
  // Recorded: the loop's connected signals plus what feeds nothing (look-up targets, physics model, diagnostics).
  for (const char* c : {"N_e", "w_inj_trg", "plant.p_im", "plant.chi_egr", "nn.NOx", "physics.NOx", "physics.soot",
                        "mpc.p_im_trg", "mpc.chi_egr_trg", "mpc.p_im_adj", "mpc.w_inj_adj", "mpc.empc_status"})
    EXPECT_NE(std::find(plan.recorded.begin(), plan.recorded.end(), c), plan.recorded.end()) << c;
}

TEST(Plan, FullLengthScenarios) {
  Scratch s;
  auto o = shipped_options(s.path());
  o.tunings = {study::Tuning::Baseline};
  const paper::StudyPlan plan = paper::make_plan(o);
  EXPECT_DOUBLE_EQ(plan.scenario(study::Scenario::Whtc).stop_s, 1900.0);  // 100 s warm-up + 1800 s
  EXPECT_DOUBLE_EQ(plan.scenario(study::Scenario::Ftp).stop_s, 1299.0);   // 100 s warm-up + 1199 s
  EXPECT_DOUBLE_EQ(plan.scenario(study::Scenario::StepRamp).stop_s, 100.0);  // 30 s warm-up + 70 s
}

TEST(Plan, MissingTuningFileIsNamed) {
  Scratch s;
  fs::create_directories(s / "tunings");
  auto o = shipped_options(s / "out");
  o.tuning_dir = s / "tunings";
  expect_error([&] { paper::make_plan(o); }, {"tuning baseline: no parameter file", (s / "tunings/baseline.ssv").string()});
}

TEST(Plan, UnknownTuningParameterNamesFileAndLine) {
  Scratch s;
  copy_tunings(s / "tunings");
  replace_in(s / "tunings/empc_b.ssv", "name=\"alpha\"", "name=\"alpah\"");
  auto o = shipped_options(s / "out");
  o.tuning_dir = s / "tunings";
  expect_error([&] { paper::make_plan(o); }, {"empc_b.ssv:", "'alpah'", "'mpc'"});
}

TEST(Plan, MissingFmuIsNamed) {
  Scratch s;
  fs::create_directories(s / "empty");
  auto o = shipped_options(s / "out");
  o.fmu_dir = s / "empty";  // nothing there and nothing next to resources/systems/closed_loop.ssd
  expect_error([&] { paper::make_plan(o); }, {"DieselAirpath.fmu", "not found"});
  o.fmu_dir = s / "no_such_folder";
  expect_error([&] { paper::make_plan(o); }, {"no_such_folder", "not a folder"});
}

TEST(Plan, SystemWithoutTheStudysSignalsOrController) {
  Scratch s;
  auto o = shipped_options(s / "out");
  o.names.controller = "ctrl";
  expect_error([&] { paper::make_plan(o); }, {"closed_loop.ssd", "no component 'ctrl'"});
  o = shipped_options(s / "out");
  o.names.emissions = "physics";  // has NOx/soot: fine
  EXPECT_NO_THROW(paper::make_plan(o));
  o.names.plant = "nn";  // the NN has no p_im output
  expect_error([&] { paper::make_plan(o); }, {"the study reads 'nn.p_im', which is not an output"});
}

// Issue 14 item 4: `paper --param C.V=X` sets a start value or parameter of any component, after the .ssd's
// bindings and after each run's tuning (EMPC-B's soot_max is 5 % in its .ssv; the run gets 7 %); a name the
// system does not have is refused up front, naming it.

TEST(Plan, ParamOverridesTheTuningInEveryRun) {
  Scratch s;
  auto o = shipped_options(s / "out");
  o.scenarios = {study::Scenario::StepRamp};
  o.tunings = {study::Tuning::B};
  o.duration_s = 0.5;
  o.figures = false;
  o.params = {"mpc.no_such_parameter=1"};
  expect_error([&] { paper::make_plan(o); }, {"no_such_parameter"});
  o.params = {"ghost.soot_max=1"};
  expect_error([&] { paper::make_plan(o); }, {"ghost"});
  o.params = {"mpc.soot_max=7"};
  const paper::StudyPlan plan = paper::make_plan(o);
  fs::create_directories(o.out_dir);
  ASSERT_EQ(plan.param_overrides.size(), 1u);
  EXPECT_EQ(plan.param_overrides[0].first, "mpc.soot_max");
  EXPECT_EQ(plan.param_overrides[0].second, "7");
  const paper::RunOutcome r = paper::run_one(plan, study::Scenario::StepRamp, study::Tuning::B, nullptr);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.soot_max_pct, 7.0);
}
