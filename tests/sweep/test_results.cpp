// Result files: round trip, and every way a file may be not whole or not ours (truncated, edited, other
// spec, other binary, wrong id, a KPI missing). And `collect` on a synthetic sweep folder (a manifest
// and result files written here, no runs): the merged CSV, the Pareto front with and without the torque
// constraint's KPI, the references' dominance count.
#include <gtest/gtest.h>

#include "dieselmpc/test_support/scratch.hpp"

#include <fstream>
#include <sstream>

#include "dieselmpc/sweep/collect.hpp"
#include "dieselmpc/sweep/hash.hpp"
#include "dieselmpc/sweep/results.hpp"
#include "dieselmpc/sweep/slurm.hpp"

using namespace dieselmpc;
using namespace dieselmpc::sweep;
namespace fs = std::filesystem;

namespace {

using test_support::read_text;

// A scratch folder of this file's tests.
struct Scratch : test_support::Scratch {
  Scratch() : test_support::Scratch("dmpc_sweep_results") {}
};

void write(const fs::path& f, const std::string& t) { std::ofstream(f, std::ios::binary) << t; }

RunResultFile sample(const std::string& id) {
  RunResultFile r;
  r.id = id;
  r.spec_hash = "00000000000000aa";
  r.binary_hash = "00000000000000bb";
  r.scenario = "step_ramp";
  r.tuning = "sweep";
  r.seed = 3;
  r.point = 7;
  r.parameters = {{"mpc.eta", "0.001"}, {"mpc.note", "tab\there, newline\nthere \\ backslash"}};
  r.ok = true;
  r.kpis = {{"cumulative_NOx_ppm_s", "ppm.s", 17148.123456789012}, {"average_soot_pct", "%", 0.1 + 0.2}};
  r.wall_s = 1.25;
  r.cpu_s = 1.5;
  r.host = "node1";
  r.engine = "threads";
  return r;
}

ManifestHeader header(const std::vector<std::string>& ids) {
  ManifestHeader m;
  m.spec_hash = "00000000000000aa";
  m.binary_hash = "00000000000000bb";
  m.ids = ids;
  return m;
}

}  // namespace

TEST(SweepResults, RoundTripKeepsEveryBit) {
  Scratch s;
  write_result(s.path(), sample("r1"));
  std::string why;
  const auto r = read_result(result_file(s.path(), "r1"), why);
  ASSERT_TRUE(r) << why;
  EXPECT_EQ(r->parameters, sample("r1").parameters);
  ASSERT_EQ(r->kpis.size(), 2u);
  EXPECT_EQ(r->kpis[0].value, 17148.123456789012);
  EXPECT_EQ(r->kpis[1].value, 0.1 + 0.2);  // shortest round-trip text, not a rounded one
  EXPECT_EQ(r->seed, 3);
  EXPECT_EQ(r->point, 7u);
  // No temporary file is left beside it.
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(s.path() / "results")) files += e.is_regular_file();
  EXPECT_EQ(files, 1u);
}

TEST(SweepResults, BrokenFilesAreNotDone) {
  Scratch s;
  const std::vector<std::string> outputs{"cumulative_NOx_ppm_s", "average_soot_pct"};
  for (const char* id : {"whole", "truncated", "edited", "other_spec", "other_binary", "wrong_id", "failed", "lacking"}) {
    RunResultFile r = sample(id);
    if (std::string(id) == "other_spec") r.spec_hash = "1111111111111111";
    if (std::string(id) == "other_binary") r.binary_hash = "2222222222222222";
    if (std::string(id) == "failed") {
      r.ok = false;
      r.error = "component 'mpc' at t = 3 s: QP failed";
      r.kpis.clear();
    }
    if (std::string(id) == "lacking") r.kpis.pop_back();
    write_result(s.path(), r);
  }
  {
    const auto f = result_file(s.path(), "truncated");
    const std::string t = read_text(f);
    write(f, t.substr(0, t.size() / 2));
  }
  {
    const auto f = result_file(s.path(), "edited");
    std::string t = read_text(f);
    t.replace(t.find("17148.12"), 8, "17148.13");
    write(f, t);
  }
  fs::copy_file(result_file(s.path(), "whole"), result_file(s.path(), "wrong_id"), fs::copy_options::overwrite_existing);
  const auto st = scan(s.path(), header({"whole", "truncated", "edited", "other_spec", "other_binary", "wrong_id", "failed", "lacking", "missing"}),
                       outputs);
  ASSERT_EQ(st.size(), 9u);
  EXPECT_EQ(st[0].state, RunState::Done);
  EXPECT_EQ(st[1].state, RunState::Invalid);
  EXPECT_NE(st[1].why.find("not whole"), std::string::npos) << st[1].why;
  EXPECT_EQ(st[2].state, RunState::Invalid);
  EXPECT_NE(st[2].why.find("checksum"), std::string::npos) << st[2].why;
  EXPECT_EQ(st[3].state, RunState::Invalid);
  EXPECT_NE(st[3].why.find("another spec or binary"), std::string::npos);
  EXPECT_EQ(st[4].state, RunState::Invalid);
  EXPECT_EQ(st[5].state, RunState::Invalid);
  EXPECT_NE(st[5].why.find("holds run whole"), std::string::npos) << st[5].why;
  EXPECT_EQ(st[6].state, RunState::Failed);
  EXPECT_EQ(st[6].why, "component 'mpc' at t = 3 s: QP failed");
  EXPECT_EQ(st[7].state, RunState::Invalid);
  EXPECT_NE(st[7].why.find("lacks the KPIs average_soot_pct"), std::string::npos) << st[7].why;
  EXPECT_EQ(st[8].state, RunState::Missing);
}

namespace {

// A sweep folder by hand: spec, manifest (the documented layout) and one result per (x, y, torque) row.
struct SyntheticSweep {
  Scratch s;
  std::vector<std::string> ids;
  void make(const std::vector<std::tuple<std::string, double, double, double>>& rows, bool with_torque) {
    const std::string spec =
        "dieselmpc-sweep 1\nsystem = loop.ssd\ntuning = t.ssv\nscenarios = step_ramp\nparam mpc.eta = list 1\n"
        "references = empc_b\nconstraint = torque_deficit_rms_Nm <= 10\n";
    write(s.path() / "spec.sweep", spec);
    std::ostringstream m;
    m << "# " << kManifestFormat << "\n#spec\t" << (s.path() / "spec.sweep").string() << "\n#spec_text_hash\t" << hex64(fnv1a64(spec))
      << "\n#spec_hash\t00000000000000aa\n#binary_hash\t00000000000000bb\n#runs\t" << rows.size() << "\nid\tscenario\ttuning\tseed\tpoint\tmpc.eta\n";
    std::size_t k = 0;
    for (const auto& [tuning, x, y, torque] : rows) {
      RunResultFile r = sample("run" + std::to_string(k));
      r.seed.reset();
      r.tuning = tuning;
      r.point = tuning == "sweep" ? k : 0;
      r.parameters = {{"mpc.eta", std::to_string(k)}};
      r.kpis = {{"cumulative_NOx_ppm_s", "ppm.s", x}, {"average_soot_pct", "%", y}};
      if (with_torque) r.kpis.push_back({"torque_deficit_rms_Nm", "N.m", torque});
      write_result(s.path(), r);
      m << r.id << "\tstep_ramp\t" << tuning << "\t\t" << r.point << "\t" << k << "\n";
      ids.push_back(r.id);
      ++k;
    }
    write(manifest_file(s.path()), m.str());
  }
  // pareto.csv's on_front column per tuning row, in manifest order.
  std::vector<int> front_flags() const {
    std::istringstream in(read_text(s.path() / "pareto.csv"));
    std::string line;
    std::getline(in, line);
    std::vector<int> flags;
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::istringstream ls(line);
      for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
      flags.push_back(std::stoi(f[f.size() - 2]));
    }
    return flags;
  }
};

}  // namespace

TEST(SweepCollect, TheTorqueConstraintShapesTheFrontWhenTheResultsCarryIt) {
  SyntheticSweep w;
  // (NOx, soot, torque deficit): run2 would dominate run0 and run1 but misses the torque limit.
  w.make({{"sweep", 10, 1, 5}, {"sweep", 5, 3, 5}, {"sweep", 4, 0.5, 30}, {"sweep", 11, 4, 1}, {"empc_b", 12, 5, 2}}, true);
  const Collected c = collect(w.s.path(), false);
  EXPECT_EQ(c.done, 5u);
  EXPECT_TRUE(c.notes.empty());
  EXPECT_EQ(w.front_flags(), (std::vector<int>{1, 1, 0, 0, 0}));
  EXPECT_NE(c.report_markdown.find("Constraint: torque_deficit_rms_Nm <= 10"), std::string::npos) << c.report_markdown;
  EXPECT_NE(c.report_markdown.find("| EMPC-B |"), std::string::npos);
  EXPECT_NE(c.report_markdown.find("dominated by 3 sweep tunings"), std::string::npos) << c.report_markdown;  // run0, run1, run3
  // sweep.csv: one row per run, every KPI at full precision.
  const std::string csv = read_text(w.s.path() / "sweep.csv");
  EXPECT_NE(csv.find("id,scenario,tuning,seed,point,mpc.eta,status,cumulative_NOx_ppm_s,average_soot_pct,torque_deficit_rms_Nm"),
            std::string::npos)
      << csv;
  EXPECT_NE(csv.find("run2,step_ramp,sweep,,2,2,ok,4,0.5,30"), std::string::npos) << csv;
}

TEST(SweepCollect, WithoutTheTorqueKpiTheFrontIsUnconstrainedAndSaysSo) {
  SyntheticSweep w;
  w.make({{"sweep", 10, 1, 5}, {"sweep", 5, 3, 5}, {"sweep", 4, 0.5, 30}, {"sweep", 11, 4, 1}, {"empc_b", 12, 5, 2}}, false);
  const Collected c = collect(w.s.path(), true);
  ASSERT_EQ(c.notes.size(), 1u);
  EXPECT_NE(c.notes[0].find("not applied: the results carry no KPI 'torque_deficit_rms_Nm'"), std::string::npos);
  EXPECT_EQ(w.front_flags(), (std::vector<int>{0, 0, 1, 0, 0}));  // run2 alone dominates the others
  EXPECT_TRUE(fs::file_size(w.s.path() / "front_step_ramp.png") > 1000);
}

TEST(SweepCollect, AMissingRunIsListedAndAChangedSpecRefused) {
  SyntheticSweep w;
  w.make({{"sweep", 10, 1, 5}, {"sweep", 5, 3, 5}}, true);
  fs::remove(result_file(w.s.path(), "run1"));
  const Collected c = collect(w.s.path(), false);
  EXPECT_EQ(c.done, 1u);
  EXPECT_EQ(c.missing, 1u);
  EXPECT_NE(read_text(w.s.path() / "sweep.csv").find("run1,,,,,nan,missing,nan,nan,nan"), std::string::npos) << read_text(w.s.path() / "sweep.csv");
  EXPECT_NE(c.report_markdown.find("- run1: no result yet"), std::string::npos) << c.report_markdown;
  std::ofstream(w.s.path() / "spec.sweep", std::ios::app) << "# edited\n";
  EXPECT_THROW((void)collect(w.s.path(), false), SweepError);
}

TEST(SweepSlurm, ATaskGetsItsShareOfTheBatch) {
  Scratch s;
  const fs::path batch = s.path() / "batch-1.ids";
  write(batch, "a\nb\nc\nd\ne\n");
  EXPECT_EQ(task_share(batch, 0, 2), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(task_share(batch, 2, 2), (std::vector<std::string>{"e"}));
  EXPECT_THROW((void)task_share(batch, 1, 5), SweepError);  // past the end: a task with no runs is a mistake
  EXPECT_THROW((void)task_share(batch, 0, 0), SweepError);
  EXPECT_THROW((void)task_share(s.path() / "none.ids", 0, 1), SweepError);
}
