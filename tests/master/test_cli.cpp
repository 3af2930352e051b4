#include <gtest/gtest.h>

#include <chrono>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>

#include "dieselmpc/csv/csv_table.hpp"
#include "fmu_builder.hpp"
#include "dieselmpc/test_paths.hpp"

using namespace dmpc_test;

namespace {

std::string cli() { return DMPC_TEST_CLI; }

struct Result {
  int status;
  std::string out;
};
Result sh(const std::string& args) {
  Result r;
  r.status = run(cli() + " " + args, r.out);
  return r;
}

std::vector<Entry> gain_entries() { return read_zip(fixture("Gain.fmu")); }

void expect_check_fails(const fs::path& fmu, const std::string& needle) {
  auto r = sh("check " + fmu.string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find(needle), std::string::npos) << "expected '" << needle << "' in:\n" << r.out;
  EXPECT_NE(r.out.find("FAILED"), std::string::npos) << r.out;
}

}  // namespace

TEST(MasterCli, HelpListsTheSubcommands) {
  auto r = sh("--help");
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.out.find("simulate"), std::string::npos);
  EXPECT_NE(r.out.find("check"), std::string::npos);
  EXPECT_EQ(sh("frobnicate").status, 2);
  EXPECT_EQ(sh("simulate --bogus x.ssd").status, 2);
  EXPECT_EQ(sh("simulate --help").status, 0);
}

TEST(MasterCli, SimulateTwoFmuSystemWithCsvInput) {
  Scratch s;
  auto r = sh("simulate " + fixture("gain_integrator.ssd").string() + " --input " + fixture("ramp.csv").string() +
              " --output " + (s / "res.csv").string());
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("10 steps"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("real-time factor"), std::string::npos) << r.out;
  auto t = dieselmpc::csv::read_csv(s / "res.csv");
  EXPECT_EQ(t.names, (std::vector<std::string>{"time", "v", "gain.y", "integrator.x", "x"}));
  EXPECT_EQ(t.units, (std::vector<std::string>{"s", "m/s", "m/s", "m", "m"}));
  ASSERT_EQ(t.rows(), 11u);
  EXPECT_EQ(t.column("time")[3], 0.3);  // written to 15 digits: what a spreadsheet shows
  EXPECT_NEAR(t.column("x").back(), 0.9, 1e-12);
  r = sh("simulate " + fixture("gain_integrator.ssd").string() + " --input " + fixture("ramp.csv").string() +
         " --kpi v,x -q -o " + (s / "k.csv").string());
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("v [m/s]: integral 0.5 m/s.s, mean 0.5, min 0 at 0 s, max 1 at 1 s, final 1"), std::string::npos) << r.out;
  // Options: Jacobi, zero-order hold, a parameter, another step, chosen columns.
  r = sh("simulate " + fixture("gain_integrator.ssd").string() + " --input " + fixture("ramp.csv").string() +
         " --algorithm jacobi --param gain.k=4 --step 0.05 --record x,gain.k -q -o " + (s / "j.csv").string());
  ASSERT_EQ(r.status, 0) << r.out;
  t = dieselmpc::csv::read_csv(s / "j.csv");
  EXPECT_EQ(t.names, (std::vector<std::string>{"time", "x", "gain.k"}));
  const double h = 0.05, n = 20;
  EXPECT_NEAR(t.column("x").back(), 2 * h * h * (n - 1) * (n - 2), 1e-12);
}

TEST(MasterCli, SimulateSingleFmuAndFailures) {
  Scratch s;
  write_file(s / "u.csv", "time,u\n0,1\n1,1\n");
  auto r = sh("simulate " + fixture("Integrator.fmu").string() + " --input " + (s / "u.csv").string() + " -q -o " +
              (s / "i.csv").string());
  ASSERT_EQ(r.status, 0) << r.out;
  auto t = dieselmpc::csv::read_csv(s / "i.csv");
  EXPECT_NEAR(t.column("Integrator.x").back(), 1.0, 1e-12);
  // The failing FMU: exit 1, the message names component, time, status and log; rows kept.
  r = sh("simulate " + fixture("Failer.fmu").string() + " --param Failer.fail_time=0.55 --stop 1 --step 0.1 -q -o " + (s / "f.csv").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("component 'Failer'"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("t = 0.5"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("deliberate failure"), std::string::npos) << r.out;
  EXPECT_EQ(dieselmpc::csv::read_csv(s / "f.csv").rows(), 6u);
  // An FMU that ends the simulation itself (fmi2Discard with fmi2Terminated, as the Reference FMUs' Stair):
  // a normal end at its last successful time, with a note.
  r = sh("simulate " + fixture("Failer.fmu").string() + " --param Failer.end_time=0.55 --stop 1 --step 0.1 -o " +
         (s / "e.csv").string());
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("component 'Failer' ended the simulation at t = 0.5"), std::string::npos) << r.out;
  EXPECT_EQ(dieselmpc::csv::read_csv(s / "e.csv").rows(), 6u);
  // No step anywhere (no --step, no DefaultExperiment stepSize): 500 steps over the run, said.
  r = sh("simulate " + fixture("Failer.fmu").string() + " --stop 2 -o " + (s / "d.csv").string());
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("using (stop - start) / 500 = 0.004 s"), std::string::npos) << r.out;
  EXPECT_EQ(dieselmpc::csv::read_csv(s / "d.csv").rows(), 501u);
  // Bad input file: named with line and column.
  write_file(s / "bad.csv", "time,v\n0,1\n0.5,x\n");
  r = sh("simulate " + fixture("gain_integrator.ssd").string() + " --input " + (s / "bad.csv").string() + " -q -o " +
         (s / "b.csv").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("bad.csv:3:2"), std::string::npos) << r.out;
}

TEST(MasterCli, CheckPassesTheFixtures) {
  for (const char* f : {"Gain.fmu", "Integrator.fmu", "Failer.fmu"}) {
    auto r = sh("check " + fixture(f).string());
    EXPECT_EQ(r.status, 0) << r.out;
    EXPECT_NE(r.out.find("passed (0 errors"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("short run"), std::string::npos) << r.out;
  }
}

TEST(MasterCli, CheckFailsEachBrokenFmu) {
  Scratch s;
  auto e = gain_entries();
  {
    auto x = e;
    x.push_back({"../../evil.txt", "x"});
    write_raw_zip(s / "slip.fmu", x);
    expect_check_fails(s / "slip.fmu", "zip slip");
  }
  {
    auto x = e;
    x.push_back({"resources/link", "/etc/passwd", S_IFLNK | 0777});
    write_zip(s / "link.fmu", x);
    expect_check_fails(s / "link.fmu", "symbolic link");
  }
  {
    auto x = e;
    x.push_back({"binaries/linux64/Gain.so", "duplicate"});
    write_raw_zip(s / "dup.fmu", x);
    expect_check_fails(s / "dup.fmu", "duplicate name");
  }
  {
    auto x = e;
    x.push_back({"resources/big.bin", std::string(300000, 'z')});
    write_zip(s / "big.fmu", x);
    auto r = sh("check --max-entry-bytes 100000 " + (s / "big.fmu").string());
    EXPECT_EQ(r.status, 1) << r.out;
    EXPECT_NE(r.out.find("resources/big.bin"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("limit of 100000 bytes"), std::string::npos) << r.out;
    EXPECT_EQ(sh("check --no-run " + (s / "big.fmu").string()).status, 0);  // fine under the default limit
  }
  edited_fmu("Gain.fmu", s / "guid.fmu", [](std::string x) { return replace(x, "gain00000001", "gain00000002"); });
  expect_check_fails(s / "guid.fmu", "GUID mismatch");
  {
    auto x = e;
    for (auto& y : x)
      if (y.name == "binaries/linux64/Gain.so") y.data = read_file(nocancel_library());
    write_zip(s / "nocancel.fmu", x);
    expect_check_fails(s / "nocancel.fmu", "fmi2CancelStep");
  }
  edited_fmu("Gain.fmu", s / "malformed.fmu", [](std::string x) { return replace(x, "</ModelStructure>", "</ModelStructur>"); });
  expect_check_fails(s / "malformed.fmu", "malformed XML");
  edited_fmu("Gain.fmu", s / "xxe.fmu", [](std::string x) {
    return replace(x, "<fmiModelDescription", "<!DOCTYPE x [<!ENTITY e SYSTEM \"file:///etc/hostname\">]>\n<fmiModelDescription");
  });
  expect_check_fails(s / "xxe.fmu", "DOCTYPE");
  edited_fmu("Gain.fmu", s / "rules.fmu", [](std::string x) {
    return replace(x, "causality=\"parameter\" variability=\"fixed\"", "causality=\"parameter\" variability=\"continuous\"");
  });
  expect_check_fails(s / "rules.fmu", "[causality-variability]");
  edited_fmu("Gain.fmu", s / "unit.fmu", [](std::string x) { return replace(x, "<Real unit=\"1\" start=\"2\"/>", "<Real unit=\"bogus\" start=\"2\"/>"); });
  expect_check_fails(s / "unit.fmu", "unit 'bogus' is not defined");
}

TEST(MasterCli, CheckUsesTheSchemaWhenPresent) {
  Scratch s;
  edited_fmu("Gain.fmu", s / "schema.fmu", [](std::string x) {
    return replace(x, "numberOfEventIndicators=\"0\"", "numberOfEventIndicators=\"0\" madeUpAttribute=\"1\"");
  });
  fs::path dir = shared_dir() / "fmi2-schema";
  if (!fs::exists(dir / "fmi2ModelDescription.xsd")) GTEST_SKIP() << "FMI 2.0 schema not found in " << dir;
  auto r = sh("check --no-run --schema-dir " + dir.string() + " " + (s / "schema.fmu").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("madeUpAttribute"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("[schema]"), std::string::npos) << r.out;
  r = sh("check --no-run --schema-dir " + (s / "nowhere").string() + " " + (s / "schema.fmu").string());
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("warn schema: NOT validated"), std::string::npos) << r.out;
  // No option: the build's copy (<build>/schemas/fmi2-schema, above the binary) is found.
  r = sh("check --no-run " + (s / "schema.fmu").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("madeUpAttribute"), std::string::npos) << r.out;
  // A binary away from any build, run away from ../shared: says where it looked, and how to give one.
  const fs::path lone = s / "bin" / "dieselmpc";
  fs::create_directories(lone.parent_path());
  fs::copy_file(cli(), lone);
  std::string out;
  EXPECT_EQ(run("cd " + s.path().string() + " && env -u DIESELMPC_FMI2_SCHEMA_DIR " + lone.string() + " check --no-run " +
                    (s / "schema.fmu").string(),
                out),
            0)
      << out;
  EXPECT_NE(out.find("schema: NOT validated against the official FMI 2.0 schema (no FMI 2.0 schema found (looked in"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("DIESELMPC_FMI2_SCHEMA_DIR"), std::string::npos) << out;
  // The environment variable names a folder.
  EXPECT_EQ(run("cd " + s.path().string() + " && DIESELMPC_FMI2_SCHEMA_DIR=" + dir.string() + " " + lone.string() +
                    " check --no-run " + (s / "schema.fmu").string(),
                out),
            1)
      << out;
  EXPECT_NE(out.find("[schema]"), std::string::npos) << out;
}

TEST(MasterCli, SimulatesTheProjectsPlantAndEmissionsFmus) {
  const fs::path fmus = fixture_dir() / "../../fmus";
  if (!fs::exists(fmus / "DieselAirpath.fmu") || !fs::exists(fmus / "EmissionsPhysics.fmu"))
    GTEST_SKIP() << "DieselAirpath.fmu / EmissionsPhysics.fmu not built in " << fmus;
  Scratch s;
  auto r = sh("simulate " + fixture("plant_emissions.ssd").string() + " --input " + fixture("tip_in.csv").string() +
              " -q -o " + (s / "pe.csv").string());
  ASSERT_EQ(r.status, 0) << r.out;
  auto t = dieselmpc::csv::read_csv(s / "pe.csv");
  ASSERT_EQ(t.rows(), 401u);
  EXPECT_EQ(t.unit("NOx"), "ppm");
  const auto& nox = t.column("NOx");
  const auto& soot = t.column("soot");
  // Starts at the steady state of the initial inputs: flat for the first second.
  for (std::size_t i = 1; i <= 99; ++i) EXPECT_NEAR(nox[i], nox[0], 1e-6 * nox[0]) << i;
  // The fuel tip-in (60 -> 120 mg/stroke over 1..1.5 s) raises NOx and gives a soot peak while the
  // turbo lags, above the soot at the end (the airpath has caught up).
  double soot_peak = 0;
  for (std::size_t i = 100; i < 250; ++i) soot_peak = std::max(soot_peak, soot[i]);
  EXPECT_GT(nox.back(), 1.2 * nox[0]);
  EXPECT_GT(soot_peak, 1.5 * soot.back());
  EXPECT_GT(soot.back(), soot[0]);
  for (double x : nox) EXPECT_TRUE(std::isfinite(x) && x > 0);
}

TEST(MasterCli, CheckSurvivesACrashingOrHangingFmu) {
  Scratch s;
  for (const auto& [name, so] : {std::pair{"crash", crash_library()}, std::pair{"hang", hang_library()}}) {
    auto e = gain_entries();
    for (auto& x : e)
      if (x.name == "binaries/linux64/Gain.so") x.data = read_file(so);
    write_zip(s / (std::string(name) + ".fmu"), e);
  }
  // The trial run is isolated: the message names the call, the simulated time and the signal.
  auto r = sh("check " + (s / "crash.fmu").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("the FMU crashed in fmi2DoStep at t = 0.3 s (step 0.1 s): signal 11"), std::string::npos) << r.out;
  r = sh("check --timeout 1 " + (s / "hang.fmu").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("fmi2DoStep at t = 0.3 s (step 0.1 s) did not return within the per-call limit of 1 s"),
            std::string::npos) << r.out;
}

// Issue 18 item 3: a modelIdentifier climbing out of the archive is refused by the identifier rule
// before it becomes a path: `check` never opens (or lists the exports of) a library outside.
TEST(MasterCli, CheckNeverResolvesTheIdentifierOutsideTheArchive) {
  Scratch s;
  std::string up;
  for (int i = 0; i < 30; ++i) up += "../";
  const std::string id = up + "usr/lib/x86_64-linux-gnu/libm";
  auto fmu = edited_fmu("Gain.fmu", s / "escape.fmu", [&](std::string md) {
    return replace(md, "modelIdentifier=\"Gain\"", "modelIdentifier=\"" + id + "\"");
  });
  auto r = sh("check " + fmu.string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("is not a C identifier"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("not found"), std::string::npos) << r.out;  // no file looked up under that name
  EXPECT_EQ(r.out.find("exports"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("not a readable ELF"), std::string::npos) << r.out;
}

// Issue 18: an FMU that exits in fmi2DoStep is not "passed"; a library constructor that crashes or
// hangs at dlopen does not take `check` down or outlive --timeout.
TEST(MasterCli, CheckReportsExitAndLoadFailuresOfTheFmu) {
  Scratch s;
  auto r = sh("check " + broken_gain_fmu("exit", s / "exit.fmu").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("exited with status 0 in fmi2DoStep at t = 0.3"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("FAILED"), std::string::npos) << r.out;
  r = sh("check " + broken_gain_fmu("crash_load", s / "crash_load.fmu").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("crashed in dlopen (library constructors): signal 11"), std::string::npos) << r.out;
  const auto t0 = std::chrono::steady_clock::now();
  r = sh("check --timeout 1 " + broken_gain_fmu("hang_load", s / "hang_load.fmu").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("did not return within the per-call limit of 1 s"), std::string::npos) << r.out;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(30));  // bounded, not a timing assertion
  r = sh("check " + broken_gain_fmu("crash_instantiate", s / "crash_inst.fmu").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("crashed in fmi2Instantiate: signal 11"), std::string::npos) << r.out;
}

// simulate --isolate: a crashing FMU is an error of ours with status 1, the rows before it kept;
// without --isolate an FMU calling exit() still ends the run with status 1, not 0.
TEST(MasterCli, SimulateIsolatedSurvivesACrashingFmu) {
  Scratch s;
  for (const char* f : {"gain_integrator.ssd", "gain.ssv", "Integrator.fmu"}) fs::copy_file(fixture(f), s / f);
  broken_gain_fmu("crash", s / "Gain.fmu");
  const std::string base = "simulate " + (s / "gain_integrator.ssd").string() + " --input " + fixture("ramp.csv").string() +
                           " -q --stop 1 --step 0.1 -o " + (s / "r.csv").string();
  auto r = sh(base + " --isolate");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("component 'gain'"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("signal 11 (Segmentation fault)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("4 rows kept"), std::string::npos) << r.out;
  EXPECT_EQ(dieselmpc::csv::read_csv(s / "r.csv").rows(), 4u);
  fs::remove(s / "Gain.fmu");
  broken_gain_fmu("exit", s / "Gain.fmu");
  // exit() skips the destructors: the extracted FMUs' cache folders must still go (they piled up in /tmp).
  const fs::path tmp = s / "tmp";
  fs::create_directories(tmp);
  r.status = run("TMPDIR=" + tmp.string() + " " + cli() + " " + base, r.out);
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("an FMU called exit() during the run"), std::string::npos) << r.out;
  EXPECT_EQ(dieselmpc::csv::read_csv(s / "r.csv").rows(), 4u);
  for (const auto& left : fs::directory_iterator(tmp)) ADD_FAILURE() << "left behind: " << left.path();
}

// Issue 18 item 8: stray --input columns are named up to 20, the rest counted (a million of them made
// 67 MB of warnings before).
TEST(MasterCli, UnmatchedInputColumnsAreCappedInTheWarnings) {
  Scratch s;
  std::string header = "time,v", row = "0,0", row2 = "1,1";
  for (int i = 0; i < 50; ++i) {
    header += ",stray" + std::to_string(i);
    row += ",0";
    row2 += ",0";
  }
  write_file(s / "in.csv", header + "\n" + row + "\n" + row2 + "\n");
  auto r = sh("simulate " + fixture("gain_integrator.ssd").string() + " --input " + (s / "in.csv").string() +
              " -q --stop 0.2 -o " + (s / "r.csv").string());
  EXPECT_EQ(r.status, 0) << r.out;
  std::size_t named = 0;
  for (std::size_t p = r.out.find("matches no system input"); p != std::string::npos; p = r.out.find("matches no system input", p + 1))
    ++named;
  EXPECT_EQ(named, 20u) << r.out;
  EXPECT_NE(r.out.find("30 more columns match no system input"), std::string::npos) << r.out;
}

// --fmu-dir: a system file whose FMUs are elsewhere (the shipped .ssd next to no FMU, run on a build's).
TEST(MasterCli, SimulateFmuDirResolvesSourcesThereFirst) {
  Scratch s;
  fs::copy_file(fixture("gain_integrator.ssd"), s / "sys.ssd");
  fs::copy_file(fixture("gain.ssv"), s / "gain.ssv");
  const std::string base = "simulate " + (s / "sys.ssd").string() + " --input " + fixture("ramp.csv").string() + " -q -o " +
                           (s / "r.csv").string();
  auto r = sh(base);  // no FMU next to the .ssd
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("FMU 'Gain.fmu' not found"), std::string::npos) << r.out;
  r = sh(base + " --fmu-dir " + fixture_dir().string());
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NEAR(dieselmpc::csv::read_csv(s / "r.csv").column("x").back(), 0.9, 1e-12);
  // A source missing from --fmu-dir is still found next to the .ssd.
  fs::create_directories(s / "fmus");
  fs::copy_file(fixture("Gain.fmu"), s / "fmus/Gain.fmu");
  fs::copy_file(fixture("Integrator.fmu"), s / "Integrator.fmu");
  r = sh(base + " --fmu-dir " + (s / "fmus").string());
  EXPECT_EQ(r.status, 0) << r.out;
  r = sh(base + " --fmu-dir " + (s / "nowhere").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("nowhere: not a folder"), std::string::npos) << r.out;
  EXPECT_EQ(sh("simulate " + fixture("Gain.fmu").string() + " --fmu-dir " + fixture_dir().string()).status, 2);
}

// Issue 14 item 7: `simulate` finds a system file's FMUs in the build's fmus/ by default, as paper, sweep and
// dyno do, so the shipped closed loop (next to no FMU) runs in place; '--fmu-dir none' looks next to it only.
TEST(MasterCli, SimulateFindsTheBuildsFmusByDefault) {
  const fs::path fmus = DMPC_TEST_FMU_DIR, ssd = fs::path(DMPC_TEST_RESOURCES_DIR) / "systems/closed_loop.ssd";
  if (!fs::exists(fmus / "HierarchicalMPC.fmu")) GTEST_SKIP() << "the project's FMUs are not built";
  Scratch s;
  write_file(s / "in.csv", "time,N_e,w_inj_trg\n0,1300,100\n1,1300,100\n");
  const std::string base = "simulate " + ssd.string() + " --input " + (s / "in.csv").string() +
                           " -q --stop 0.2 -o " + (s / "r.csv").string();
  auto r = sh(base);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(dieselmpc::csv::read_csv(s / "r.csv").rows(), 5u);
  r = sh(base + " --fmu-dir none");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("not found"), std::string::npos) << r.out;
}
