#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "fmu_builder.hpp"
#include "dieselmpc/common/file_crc32.hpp"
#include "dieselmpc/import/archive.hpp"
#include "dieselmpc/nnweights/crc32.hpp"
#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/import/model_description.hpp"

using namespace dieselmpc::master;
using namespace dmpc_test;

namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

std::vector<Entry> gain_entries() { return read_zip(fixture("Gain.fmu")); }

}  // namespace

// ---------------------------------------------------------------- archive

TEST(MasterArchive, ExtractsTheFixture) {
  Scratch s;
  extract_archive(fixture("Gain.fmu"), s.path());
  EXPECT_TRUE(fs::exists(s / "modelDescription.xml"));
  EXPECT_TRUE(fs::exists(s / "binaries/linux64/Gain.so"));
}

TEST(MasterArchive, EntryNameRules) {
  EXPECT_EQ(unsafe_entry_reason("binaries/linux64/a.so"), "");
  EXPECT_NE(unsafe_entry_reason("../evil.so"), "");
  EXPECT_NE(unsafe_entry_reason("resources/../../evil"), "");
  EXPECT_NE(unsafe_entry_reason("/etc/passwd"), "");
  EXPECT_NE(unsafe_entry_reason("C:/x"), "");
  EXPECT_NE(unsafe_entry_reason("a\\..\\b"), "");
  EXPECT_NE(unsafe_entry_reason("a//b"), "");
  EXPECT_NE(unsafe_entry_reason(""), "");
}

TEST(MasterArchive, RejectsZipSlip) {
  Scratch s;
  auto e = gain_entries();
  e.push_back({"resources/../../escaped.txt", "pwned"});
  write_raw_zip(s / "slip.fmu", e);  // libzip would normalise nothing, but be explicit
  fs::create_directories(s / "out");
  auto msg = error_of([&] { extract_archive(s / "slip.fmu", s / "out"); });
  EXPECT_NE(msg.find("zip slip"), std::string::npos) << msg;
  EXPECT_NE(msg.find("resources/../../escaped.txt"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(s.path().parent_path() / "escaped.txt"));
  e.back().name = "/tmp/absolute.txt";
  write_raw_zip(s / "abs.fmu", e);
  msg = error_of([&] { extract_archive(s / "abs.fmu", s / "out2"); });
  EXPECT_NE(msg.find("absolute path"), std::string::npos) << msg;
}

TEST(MasterArchive, RejectsSymlinkEntry) {
  Scratch s;
  auto e = gain_entries();
  e.push_back({"resources/link", "/etc/passwd", S_IFLNK | 0777});
  write_zip(s / "link.fmu", e);
  fs::create_directories(s / "out");
  auto msg = error_of([&] { extract_archive(s / "link.fmu", s / "out"); });
  EXPECT_NE(msg.find("symbolic link"), std::string::npos) << msg;
  EXPECT_NE(msg.find("resources/link"), std::string::npos) << msg;
  EXPECT_FALSE(fs::is_symlink(s / "out/resources/link"));
}

TEST(MasterArchive, RejectsDuplicateNames) {
  Scratch s;
  auto e = gain_entries();
  e.push_back({"modelDescription.xml", "<evil/>"});
  write_raw_zip(s / "dup.fmu", e);
  fs::create_directories(s / "out");
  auto msg = error_of([&] { extract_archive(s / "dup.fmu", s / "out"); });
  EXPECT_NE(msg.find("duplicate"), std::string::npos) << msg;
}

TEST(MasterArchive, RejectsOversizedEntries) {
  Scratch s;
  auto e = gain_entries();
  std::size_t largest = 0;  // Gain.so: ~20 kB in a release build, ~100 kB with the sanitizers
  for (const auto& x : e) largest = std::max(largest, x.data.size());
  e.push_back({"resources/big.bin", std::string(largest + 200000, 'x')});  // compresses to almost nothing
  write_zip(s / "big.fmu", e);
  ExtractLimits lim;
  lim.max_entry_bytes = largest + 100000;
  fs::create_directories(s / "out");
  auto msg = error_of([&] { extract_archive(s / "big.fmu", s / "out", lim); });
  EXPECT_NE(msg.find("resources/big.bin"), std::string::npos) << msg;
  EXPECT_NE(msg.find("limit"), std::string::npos) << msg;
  ExtractLimits total;
  total.max_total_bytes = largest + 150000;
  fs::create_directories(s / "out2");
  msg = error_of([&] { extract_archive(s / "big.fmu", s / "out2", total); });
  EXPECT_NE(msg.find("total limit"), std::string::npos) << msg;
  ExtractLimits count;
  count.max_entries = 2;
  fs::create_directories(s / "out3");
  EXPECT_NE(error_of([&] { extract_archive(s / "big.fmu", s / "out3", count); }).find("entries"), std::string::npos);
}

TEST(MasterArchive, RejectsNonZip) {
  Scratch s;
  write_file(s / "x.fmu", "this is not a zip file");
  auto msg = error_of([&] { extract_archive(s / "x.fmu", s.path()); });
  EXPECT_NE(msg.find("x.fmu"), std::string::npos) << msg;
}

// The resources/ entries from the zip's directory: checked against the bytes the entries inflate to (extracted by
// extract_archive, CRC'd on disk) on the build's HierarchicalMPC.fmu, which carries the LPV table.
TEST(MasterArchive, ListsTheResourcesOfABuiltFmu) {
  const fs::path fmu = fs::path(DMPC_TEST_FMU_DIR) / "HierarchicalMPC.fmu";
  const auto entries = list_resource_entries(fmu);
  Scratch s;
  extract_archive(fmu, s.path());
  std::vector<std::string> names;
  for (const auto& e : entries) {
    SCOPED_TRACE(e.name);
    names.push_back(e.name);
    ASSERT_TRUE(fs::is_regular_file(s / e.name));
    EXPECT_EQ(e.crc32, dieselmpc::file_crc32(s / e.name));
    EXPECT_EQ(e.size_bytes, fs::file_size(s / e.name));
  }
  EXPECT_NE(std::find(names.begin(), names.end(), "resources/lpv_tables.txt"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "resources/baseline_calibration.csv"), names.end());
  // Every file the extraction put under resources/ is listed, and nothing else.
  std::size_t on_disk = 0;
  for (const auto& f : fs::recursive_directory_iterator(s / "resources")) on_disk += f.is_regular_file() ? 1 : 0;
  EXPECT_EQ(on_disk, entries.size());
}

TEST(MasterArchive, ListsOnlyResourceFilesWithTheirRecordedCrc) {
  Scratch s;
  write_zip(s / "r.fmu", {{"modelDescription.xml", "<x/>"},
                          {"resources/", ""},
                          {"resources/a.txt", "123456789"},
                          {"resources/sub/b.csv", "b"},
                          {"resourcesX/c.txt", "c"},
                          {"binaries/resources/d.txt", "d"}});
  const auto entries = list_resource_entries(s / "r.fmu");
  ASSERT_EQ(entries.size(), 2u);
  EXPECT_EQ(entries[0].name, "resources/a.txt");
  EXPECT_EQ(entries[0].crc32, 0xCBF43926u);  // the standard check value of CRC-32 over "123456789"
  EXPECT_EQ(entries[0].size_bytes, 9u);
  EXPECT_EQ(entries[1].name, "resources/sub/b.csv");
  EXPECT_EQ(entries[1].crc32, dieselmpc::nn::crc32("b"));
  // An archive without resources/ is no error: it carries none.
  EXPECT_TRUE(list_resource_entries(fixture("Gain.fmu")).empty());
}

TEST(MasterArchive, ListingAMissingOrCorruptArchiveNamesIt) {
  Scratch s;
  std::string msg = error_of([&] { (void)list_resource_entries(s / "absent.fmu"); });
  EXPECT_NE(msg.find("absent.fmu"), std::string::npos) << msg;
  // The build's FMU cut in half: its central directory (at the end) is gone.
  const std::string bytes = read_file(fs::path(DMPC_TEST_FMU_DIR) / "HierarchicalMPC.fmu");
  write_file(s / "cut.fmu", bytes.substr(0, bytes.size() / 2));
  msg = error_of([&] { (void)list_resource_entries(s / "cut.fmu"); });
  EXPECT_NE(msg.find("cut.fmu"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not a readable FMU archive"), std::string::npos) << msg;
  write_file(s / "text.fmu", "this is not a zip file");
  msg = error_of([&] { (void)list_resource_entries(s / "text.fmu"); });
  EXPECT_NE(msg.find("text.fmu"), std::string::npos) << msg;
}

// The model description's parser, FMI rules and schema validation are modelDescription/'s and are
// tested with it (tests/fmi_layer/test_vendor_descriptions.cpp, on these same fixtures).

TEST(MasterModelDescription, ParseErrorsAreImportErrors) {
  std::string xml = read_file(fixture_dir() / "gain/stage/modelDescription.xml");
  std::string msg;
  try {
    parse_model_description_text(replace(xml, "</ModelVariables>", "</ModelVariable>"), "broken.xml");
  } catch (const ImportError& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("broken.xml:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("malformed XML"), std::string::npos) << msg;
  EXPECT_EQ(parse_model_description(fixture_dir() / "gain/stage/modelDescription.xml").find("k")->start.value(), "2");
}

// ---------------------------------------------------------------- binding and instances

TEST(MasterFmu, LoadsInstantiatesAndSetsByName) {
  auto fmu = Fmu::load(fixture("Gain.fmu"));
  Instance in(fmu, "g1");
  in.set_real("k", 3.0);
  in.setup_experiment(0.0, 1.0);
  in.enter_initialization_mode();
  in.set_real("u", 1.5);
  in.exit_initialization_mode();
  EXPECT_DOUBLE_EQ(in.get_real("y"), 4.5);
  EXPECT_EQ(in.do_step(0.0, 0.1), fmi2OK);
  EXPECT_THROW(in.get_real("nope"), ImportError);
  EXPECT_THROW(in.get_integer("y"), FmuError);  // y is Real
  EXPECT_THROW(in.set_from_text("u", "abc"), FmuError);
  EXPECT_THROW(in.set_real("u", std::nan("")), FmuError);  // the FMU refuses NaN, the error says so
  // Two instances of one FMU are independent.
  Instance in2(fmu, "g2");
  in2.setup_experiment(0.0);
  in2.enter_initialization_mode();
  in2.exit_initialization_mode();
  EXPECT_DOUBLE_EQ(in2.get_real("k"), 2.0);
  EXPECT_DOUBLE_EQ(in.get_real("k"), 3.0);
}

TEST(MasterFmu, StateSaveRestore) {
  auto fmu = Fmu::load(fixture("Integrator.fmu"));
  Instance in(fmu, "i");
  in.setup_experiment(0.0);
  in.enter_initialization_mode();
  in.exit_initialization_mode();
  in.set_real("u", 1.0);
  ASSERT_EQ(in.do_step(0.0, 0.5), fmi2OK);
  fmi2FMUstate s = in.save_state();
  ASSERT_EQ(in.do_step(0.5, 0.5), fmi2OK);
  EXPECT_DOUBLE_EQ(in.get_real("x"), 1.0);
  in.restore_state(s);
  EXPECT_DOUBLE_EQ(in.get_real("x"), 0.5);
  auto bytes = in.serialize_state(s);
  fmi2FMUstate s2 = in.deserialize_state(bytes);
  in.restore_state(s2);
  EXPECT_DOUBLE_EQ(in.get_real("x"), 0.5);
  in.free_state(s);
  in.free_state(s2);
}

TEST(MasterFmu, WrongGuidIsRefusedWithTheFmuLog) {
  Scratch s;
  edited_fmu("Gain.fmu", s / "g.fmu", [](std::string x) {
    return replace(x, "{6f1c9a52-0d4b-4f7e-9a3e-gain00000001}", "{00000000-0000-0000-0000-000000000000}");
  });
  auto fmu = Fmu::load(s / "g.fmu");
  auto msg = error_of([&] { Instance in(fmu, "g"); });
  EXPECT_NE(msg.find("fmi2Instantiate"), std::string::npos) << msg;
  EXPECT_NE(msg.find("GUID mismatch"), std::string::npos) << msg;  // the FMU's own log line
}

TEST(MasterFmu, MissingFunctionIsNamed) {
  Scratch s;
  auto e = gain_entries();
  for (auto& x : e)
    if (x.name == "binaries/linux64/Gain.so") x.data = read_file(nocancel_library());
  write_zip(s / "nocancel.fmu", e);
  auto msg = error_of([&] { Fmu::load(s / "nocancel.fmu"); });
  EXPECT_NE(msg.find("missing mandatory FMI 2.0 Co-Simulation function: fmi2CancelStep"), std::string::npos) << msg;
}

TEST(MasterFmu, ImportErrorsNameTheProblem) {
  Scratch s;
  auto e = gain_entries();
  std::erase_if(e, [](const Entry& x) { return x.name == "binaries/linux64/Gain.so"; });
  write_zip(s / "nobin.fmu", e);
  EXPECT_NE(error_of([&] { Fmu::load(s / "nobin.fmu"); }).find("binaries/linux64/Gain.so not found"), std::string::npos);
  edited_fmu("Gain.fmu", s / "me.fmu", [](std::string x) {
    return replace(x, "<CoSimulation modelIdentifier=\"Gain\"", "<ModelExchange modelIdentifier=\"Gain\"");
  });
  EXPECT_NE(error_of([&] { Fmu::load(s / "me.fmu"); }).find("no <CoSimulation>"), std::string::npos);
  EXPECT_NE(error_of([&] { Fmu::load(s / "absent.fmu"); }).find("not found"), std::string::npos);
}

TEST(MasterFmu, RuleViolationsWarnOrRefuse) {
  Scratch s;
  edited_fmu("Gain.fmu", s / "minor.fmu", [](std::string x) { return replace(x, "<Real unit=\"1\" start=\"2\"/>", "<Real unit=\"bogus\" start=\"2\"/>"); });
  auto fmu = Fmu::load(s / "minor.fmu");  // lenient: loads, keeps the problem as a warning
  ASSERT_EQ(fmu->warnings().size(), 1u);
  EXPECT_NE(fmu->warnings()[0].find("unit 'bogus'"), std::string::npos) << fmu->warnings()[0];
  LoadOptions strict;
  strict.strict = true;
  EXPECT_NE(error_of([&] { Fmu::load(s / "minor.fmu", strict); }).find("[unit-defined]"), std::string::npos);
  edited_fmu("Gain.fmu", s / "dup.fmu", [](std::string x) { return replace(x, "name=\"k\"", "name=\"u\""); });
  EXPECT_NE(error_of([&] { Fmu::load(s / "dup.fmu"); }).find("[name-unique]"), std::string::npos);
}

TEST(MasterFmu, OncePerProcessIsHonoured) {
  Scratch s;
  edited_fmu("Gain.fmu", s / "once.fmu", [](std::string x) {
    return replace(x, "canBeInstantiatedOnlyOncePerProcess=\"false\"", "canBeInstantiatedOnlyOncePerProcess=\"true\"");
  });
  auto fmu = Fmu::load(s / "once.fmu");
  {
    Instance a(fmu, "a");
    auto msg = error_of([&] { Instance b(fmu, "b"); });
    EXPECT_NE(msg.find("canBeInstantiatedOnlyOncePerProcess"), std::string::npos) << msg;
  }
  Instance c(fmu, "c");  // the first one is gone: allowed again
  SUCCEED();
}
