// "FMU resources": what the study's FMUs carry in resources/ against a source tree's files of the same name. The
// source trees here are made from the build's own FMUs (their extracted resources, one changed), so the rows do not
// depend on whether the build is fresh; the CLI test runs `dieselmpc paper` on a data folder with one file changed.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <fstream>

#include "dieselmpc/common/file_crc32.hpp"
#include "dieselmpc/import/archive.hpp"
#include "dieselmpc/paper/fmu_resources.hpp"
#include "paper_testkit.hpp"

using namespace dieselmpc;
using namespace paper_test;
using paper::ResourceMatch;

namespace {

const fs::path kFmuDir = DMPC_TEST_FMU_DIR;

void write_file(const fs::path& f, const std::string& text) {
  fs::create_directories(f.parent_path());
  std::ofstream(f, std::ios::binary) << text;
}

const paper::ResourceEntry& entry(const paper::FmuResources& f, const std::string& name) {
  for (const auto& e : f.entries)
    if (e.entry == name) return e;
  throw std::runtime_error(f.fmu.string() + " has no entry " + name);
}

}  // namespace

TEST(FmuResources, FileCrc32IsZlibs) {
  Scratch s;
  write_file(s / "check.txt", "123456789");
  EXPECT_EQ(file_crc32(s / "check.txt"), 0xCBF43926u);  // the standard check value
  EXPECT_EQ(crc32_hex(0x0000beefu), "0000beef");
  try {
    (void)file_crc32(s / "absent.txt");
    ADD_FAILURE() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("absent.txt"), std::string::npos) << e.what();
  }
}

// Same, DIFFERS, no counterpart, several and an unreadable archive, in one source tree: HierarchicalMPC's LPV table
// as packed (same), its baseline calibration with a line added (differs), DieselAirpath's engine parameters in two
// folders (several) and its other files nowhere (no counterpart).
TEST(FmuResources, RowsAgainstASourceTree) {
  Scratch s;
  const fs::path mpc = kFmuDir / "HierarchicalMPC.fmu", plant = kFmuDir / "DieselAirpath.fmu";
  fs::create_directories(s / "mpc");
  fs::create_directories(s / "plant");
  master::extract_archive(mpc, s / "mpc");
  master::extract_archive(plant, s / "plant");
  const fs::path tree = s / "repo/resources";
  fs::create_directories(tree / "lpv");
  fs::copy_file(s / "mpc/resources/lpv_tables.txt", tree / "lpv/lpv_tables.txt");
  write_file(tree / "calibration/baseline_calibration.csv",
             read_text(s / "mpc/resources/baseline_calibration.csv") + "# changed after the FMU was built\n");
  for (const char* d : {"a", "b"}) {
    fs::create_directories(tree / d);
    fs::copy_file(s / "plant/resources/engine_parameters.txt", tree / d / "engine_parameters.txt");
  }
  write_file(s / "broken.fmu", "not a zip | at all");

  // A trailing separator on the folder changes nothing (the paths stay relative to its parent).
  const auto p = paper::fmu_resource_provenance({mpc, plant, s / "broken.fmu"}, s / "repo/resources/");
  EXPECT_TRUE(p.resources_error.empty()) << p.resources_error;
  ASSERT_EQ(p.fmus.size(), 3u);

  const auto& lpv = entry(p.fmus[0], "resources/lpv_tables.txt");
  EXPECT_EQ(lpv.match, ResourceMatch::Same);
  EXPECT_EQ(lpv.source, fs::path("resources/lpv/lpv_tables.txt"));
  EXPECT_EQ(lpv.crc32, file_crc32(tree / "lpv/lpv_tables.txt"));
  EXPECT_EQ(lpv.source_crc32, lpv.crc32);
  const auto& cal = entry(p.fmus[0], "resources/baseline_calibration.csv");
  EXPECT_EQ(cal.match, ResourceMatch::Differs);
  EXPECT_EQ(cal.source, fs::path("resources/calibration/baseline_calibration.csv"));
  EXPECT_EQ(cal.crc32, file_crc32(s / "mpc/resources/baseline_calibration.csv"));
  EXPECT_EQ(cal.source_crc32, file_crc32(tree / "calibration/baseline_calibration.csv"));
  EXPECT_NE(cal.crc32, cal.source_crc32);
  EXPECT_EQ(entry(p.fmus[1], "resources/engine_parameters.txt").match, ResourceMatch::Several);
  EXPECT_EQ(entry(p.fmus[1], "resources/smoke_limiter.csv").match, ResourceMatch::NoCounterpart);
  EXPECT_TRUE(p.fmus[2].entries.empty());
  EXPECT_NE(p.fmus[2].error.find("broken.fmu"), std::string::npos) << p.fmus[2].error;

  // One note, for the one that differs, naming both files and both CRCs.
  const auto notes = paper::stale_resource_notes(p);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find(mpc.string() + " carries resources/baseline_calibration.csv (crc32 " + crc32_hex(cal.crc32) + ")"),
            std::string::npos) << notes[0];
  EXPECT_NE(notes[0].find("resources/calibration/baseline_calibration.csv is " + crc32_hex(cal.source_crc32)), std::string::npos)
      << notes[0];
  EXPECT_NE(notes[0].find("Rebuild"), std::string::npos) << notes[0];

  // The section's table: a row per entry plus the unreadable archive's, each with its verdict.
  const auto tables = markdown_tables(paper::fmu_resources_markdown(p));
  ASSERT_EQ(tables.size(), 1u);
  const MdTable& t = tables[0];
  ASSERT_EQ(t.size(), 1 + p.fmus[0].entries.size() + p.fmus[1].entries.size() + 1);
  auto row = [&](const std::string& entry_cell) -> std::vector<std::string> {
    for (const auto& r : t)
      if (r.size() == 5 && r[1] == entry_cell) return r;
    ADD_FAILURE() << "no row for " << entry_cell;
    return {"", "", "", "", ""};
  };
  EXPECT_EQ(row("`resources/lpv_tables.txt`")[3], "`resources/lpv/lpv_tables.txt`");
  EXPECT_EQ(row("`resources/lpv_tables.txt`")[4], "same");
  EXPECT_EQ(row("`resources/lpv_tables.txt`")[2], crc32_hex(lpv.crc32));
  EXPECT_EQ(row("`resources/baseline_calibration.csv`")[4], "**DIFFERS**");
  EXPECT_EQ(row("`resources/engine_parameters.txt`")[3], "several, not compared");
  EXPECT_EQ(row("`resources/smoke_limiter.csv`")[3], "no counterpart");
  EXPECT_EQ(t.back()[0], "`" + (s / "broken.fmu").string() + "`");
  EXPECT_NE(t.back()[1].find("archive not read"), std::string::npos) << t.back()[1];
}

TEST(FmuResources, WithoutASourceFolderNothingIsCompared) {
  const auto p = paper::fmu_resource_provenance({kFmuDir / "HierarchicalMPC.fmu", kFmuDir / "EmissionsPhysics.fmu"}, {});
  ASSERT_EQ(p.fmus.size(), 2u);
  ASSERT_FALSE(p.fmus[0].entries.empty());
  for (const auto& e : p.fmus[0].entries) EXPECT_EQ(e.match, ResourceMatch::NotCompared) << e.entry;
  EXPECT_TRUE(p.fmus[1].entries.empty());  // the physics model carries no resources
  EXPECT_TRUE(paper::stale_resource_notes(p).empty());
  EXPECT_NE(paper::fmu_resources_markdown(p).find("(no resources/ files)"), std::string::npos);
  Scratch s;
  const auto missing = paper::fmu_resource_provenance({kFmuDir / "HierarchicalMPC.fmu"}, s / "absent");
  EXPECT_NE(missing.resources_error.find("absent"), std::string::npos) << missing.resources_error;
  for (const auto& e : missing.fmus[0].entries) EXPECT_EQ(e.match, ResourceMatch::NotCompared) << e.entry;
}

// The command as a user runs it, on a data folder ($DIESELMPC_DATA_DIR) whose LPV table changed after the build: the
// note on stderr before the runs, DIFFERS in the report, and the study's exit status and outputs as without it.
TEST(FmuResources, CommandNotesAStaleFmuAndStillSucceeds) {
  Scratch s;
  const fs::path src = DMPC_TEST_SOURCE_DIR, data = s / "data";
  fs::create_directories(data / "resources/emissionsnn");
  for (const char* d : {"calibration", "dieselairpath", "hierarchicalmpc", "lpv", "systems"})
    fs::copy(src / "resources" / d, data / "resources" / d, fs::copy_options::recursive);
  fs::copy_file(src / "resources/emissionsnn/emissions_nn.weights", data / "resources/emissionsnn/emissions_nn.weights");
  fs::create_directory_symlink(src / "cycles", data / "cycles");
  fs::create_directory_symlink(kFmuDir, data / "fmus");
  std::ofstream(data / "resources/lpv/lpv_tables.txt", std::ios::app) << "# changed after the FMU was built\n";

  std::string out;
  const int st = run_cli_in(data, "paper --quiet --scenarios step_ramp --tunings baseline --duration 2 --no-figures --out " +
                                      (s / "o").string(),
                            out);
  EXPECT_EQ(st, 0) << out;
  const std::string note = "dieselmpc paper: note: " + (fs::canonical(kFmuDir) / "HierarchicalMPC.fmu").string() +
                           " carries resources/lpv_tables.txt (crc32 ";
  EXPECT_NE(out.find(note), std::string::npos) << out;
  EXPECT_NE(out.find("resources/lpv/lpv_tables.txt is " + crc32_hex(file_crc32(data / "resources/lpv/lpv_tables.txt"))),
            std::string::npos) << out;
  const std::string report = read_text(s / "o/report.md");
  const auto at = report.find("## FMU resources");
  ASSERT_NE(at, std::string::npos);
  EXPECT_LT(at, report.find("## Runs"));
  EXPECT_NE(report.find("| `resources/lpv_tables.txt` |"), std::string::npos);
  EXPECT_NE(report.find("`resources/lpv/lpv_tables.txt` ("), std::string::npos);
  EXPECT_NE(report.find("**DIFFERS**"), std::string::npos);
  EXPECT_TRUE(fs::is_regular_file(s / "o/runs.csv"));
}
