// The slave seam (master/import/include/dieselmpc/import/slave.hpp): the closed loop of resources/systems/closed_loop.ssd
// with its four units linked into this test and run through fmu/common's adapter without dlopen
// (tests/support's in_process_units) gives bit for bit the same run as with the dlopen'ed FMUs, whether every
// component or one of them (through ExecutionOptions::make_slave) is in-process. The units feed each other, so
// a difference anywhere would show in every signal of the loop.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/system/ssp.hpp"
#include "dieselmpc/system/system.hpp"
#include "dieselmpc/test_support/in_process_units.hpp"
#include "dieselmpc/test_support/scratch.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::master;

namespace {

const fs::path kFmuDir = DMPC_TEST_FMU_DIR;
const fs::path kClosedLoop = fs::path(DMPC_TEST_SOURCE_DIR) / "resources/systems/closed_loop.ssd";

System closed_loop() {
  SystemSpec spec = parse_ssd(kClosedLoop);
  for (auto& c : spec.components) c.source = kFmuDir / c.source_text;  // the build's FMUs
  return build_system(std::move(spec));
}

struct Trace {
  std::vector<std::string> names;
  std::vector<std::vector<double>> rows;  // every signal at every communication point
  RunSummary summary;
};

Trace run(const System& sys, const SlaveFactory& make_slave) {
  ExecutionOptions o;
  o.start = 0;
  o.stop = 3;  // 60 steps of the .ssd's 0.05 s
  o.make_slave = make_slave;
  Execution exe(sys, o);
  // A tip-in: the EMPC and the airpath MPC both act, the NN's inputs move.
  exe.set_input("N_e", TimeSeries({0.0, 3.0}, {1500.0, 1700.0}, Interpolation::Linear, "N_e"));
  exe.set_input("w_inj_trg", TimeSeries({0.0, 1.0, 1.2, 3.0}, {20.0, 20.0, 45.0, 45.0}, Interpolation::Linear, "w"));
  Trace tr;
  for (const auto& s : exe.signals()) tr.names.push_back(s.name);
  exe.initialize();
  tr.rows.push_back(exe.values());
  for (bool more = true; more;) {
    more = exe.step();
    tr.rows.push_back(exe.values());
  }
  tr.summary = exe.finish();
  return tr;
}

}  // namespace

// A trace of every signal at every communication point, bit for bit against the other one.
void expect_bit_identical(const Trace& dl, const Trace& ip) {
  ASSERT_EQ(dl.names, ip.names);
  ASSERT_EQ(dl.rows.size(), 61u);  // the start and 60 steps
  ASSERT_EQ(dl.rows.size(), ip.rows.size());
  EXPECT_EQ(dl.summary.steps, ip.summary.steps);
  std::size_t moved = 0;
  for (std::size_t r = 0; r < dl.rows.size(); ++r)
    for (std::size_t i = 0; i < dl.names.size(); ++i) {
      const double a = dl.rows[r][i], b = ip.rows[r][i];
      EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0) << dl.names[i] << " at row " << r << ": " << a << " vs " << b;
      if (r > 0 && dl.rows[r][i] != dl.rows[0][i]) ++moved;
    }
  EXPECT_GT(moved, 100u);  // the loop did move: the comparison is not one of constants
}

TEST(MasterInProcess, LinkedUnitLoadsWithoutALibrary) {
  const auto fmu = dieselmpc::test_support::in_process_unit("EmissionsNN");
  EXPECT_TRUE(fmu->linked_in_process());
  EXPECT_FALSE(Fmu::load(kFmuDir / "EmissionsNN.fmu")->linked_in_process());
  EXPECT_EQ(fmu->model_description().model_name, "EmissionsNN");
  Instance in(fmu, "nn");
  EXPECT_EQ(in.origin(), "EmissionsNN.fmu");  // messages name the archive, as when it is loaded
  in.setup_experiment(0.0);
  in.enter_initialization_mode();
  in.exit_initialization_mode();
  EXPECT_EQ(in.do_step(0.0, 0.05), fmi2OK);
  EXPECT_GT(in.get_real("NOx"), 0.0);
}

// While UnitsInProcess lives, the build's product archives (also through a link) load in-process, nothing else.
TEST(MasterInProcess, OnlyTheBuildsProductArchivesLoadInProcess) {
  dieselmpc::test_support::Scratch dir("dmpc-in-process");
  std::filesystem::create_symlink(kFmuDir / "DieselAirpath.fmu", dir / "Plant.fmu");
  std::filesystem::copy_file(kFmuDir / "DieselAirpath.fmu", dir / "DieselAirpath.fmu");
  {
    const dieselmpc::test_support::UnitsInProcess linked;
    EXPECT_TRUE(Fmu::load(kFmuDir / "HierarchicalMPC.fmu")->linked_in_process());
    EXPECT_TRUE(Fmu::load(dir / "Plant.fmu")->linked_in_process());
    EXPECT_EQ(Fmu::load(dir / "Plant.fmu")->file(), dir / "Plant.fmu");  // messages name the file loaded
    EXPECT_FALSE(Fmu::load(dir / "DieselAirpath.fmu")->linked_in_process());  // a copy: its own archive
    LoadOptions isolated;
    isolated.isolated = true;
    EXPECT_FALSE(Fmu::load(kFmuDir / "EmissionsPhysics.fmu", isolated)->linked_in_process());
  }
  EXPECT_FALSE(Fmu::load(kFmuDir / "HierarchicalMPC.fmu")->linked_in_process());  // ended with the guard
}

TEST(MasterInProcess, ClosedLoopWithEveryUnitInProcessIsBitIdenticalToTheDlopenedFmus) {
  const System dlopened = closed_loop();
  const System linked = [] {
    const dieselmpc::test_support::UnitsInProcess in_process;
    return closed_loop();
  }();
  ASSERT_EQ(linked.components().size(), 4u);
  for (const auto& c : linked.components()) EXPECT_TRUE(c.fmu->linked_in_process()) << c.name;
  for (const auto& c : dlopened.components()) EXPECT_FALSE(c.fmu->linked_in_process()) << c.name;
  expect_bit_identical(run(dlopened, {}), run(linked, {}));
}

TEST(MasterInProcess, ClosedLoopWithTheNetworkInProcessIsBitIdenticalToTheDlopenedFmu) {
  const System sys = closed_loop();
  const auto nn = dieselmpc::test_support::in_process_unit("EmissionsNN");
  int in_process_slaves = 0;
  const SlaveFactory in_process_nn = [&](const Component& c, bool logging, const Instance::LogSink& sink)
      -> std::unique_ptr<Slave> {
    if (c.name != "nn") return std::make_unique<Instance>(c.fmu, c.name, logging, sink);
    ++in_process_slaves;
    return std::make_unique<Instance>(nn, c.name, logging, sink);
  };
  const Trace dl = run(sys, {});
  const Trace ip = run(sys, in_process_nn);
  EXPECT_EQ(in_process_slaves, 1);
  expect_bit_identical(dl, ip);
}

// The factory must answer with a slave for every component: none is an error naming the component.
TEST(MasterInProcess, FactoryWithoutASlaveIsAnError) {
  const System sys = closed_loop();
  ExecutionOptions o;
  o.stop = 0.1;
  o.make_slave = [](const Component&, bool, const Instance::LogSink&) { return std::unique_ptr<Slave>(); };
  Execution exe(sys, o);
  exe.set_input("N_e", 1500.0);
  exe.set_input("w_inj_trg", 20.0);
  EXPECT_THROW(exe.initialize(), SimulationError);
}
