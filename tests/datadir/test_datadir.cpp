#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <vector>
#include <optional>
#include <string>
#include <unistd.h>

#include "dieselmpc/datadir/datadir.hpp"
#include "dieselmpc/test_paths.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc;

namespace {

// Sets or clears $DIESELMPC_DATA_DIR for one test and restores it afterwards.
struct DataDirEnv {
  std::optional<std::string> saved;
  DataDirEnv() {
    if (const char* v = std::getenv("DIESELMPC_DATA_DIR")) saved = v;
  }
  ~DataDirEnv() {
    if (saved) ::setenv("DIESELMPC_DATA_DIR", saved->c_str(), 1);
    else ::unsetenv("DIESELMPC_DATA_DIR");
  }
};

}  // namespace

// The test executable lives in <build>/tests/datadir/: the build tree's share/dieselmpc is found above
// it, and its links lead to the checkout's resources/ and cycles/ and to <build>/fmus, the same folders
// the build used to compile in.
TEST(DataDir, BuildTreeIsFoundAboveTheExecutable) {
  DataDirEnv env;
  ::unsetenv("DIESELMPC_DATA_DIR");
  const datadir::Found f = datadir::find();
  EXPECT_EQ(f.dir, fs::path(DMPC_TEST_BUILD_DIR) / "share" / "dieselmpc");
  EXPECT_NE(f.how.find("beside the executable"), std::string::npos) << f.how;
  EXPECT_EQ(datadir::resources_dir(), fs::canonical(DMPC_TEST_RESOURCES_DIR));
  EXPECT_EQ(datadir::cycles_dir(), fs::canonical(DMPC_TEST_CYCLES_DIR));
  EXPECT_EQ(datadir::fmu_dir(), fs::canonical(DMPC_TEST_FMU_DIR));
  EXPECT_TRUE(fs::is_regular_file(datadir::resources_dir() / "systems" / "closed_loop.ssd"));
  EXPECT_TRUE(fs::is_regular_file(datadir::cycles_dir() / "whtc.csv"));
}

TEST(DataDir, EnvironmentOverridesAndATypoIsAnError) {
  DataDirEnv env;
  const fs::path dir = fs::temp_directory_path() / ("dmpc_datadir_" + std::to_string(::getpid()));
  fs::create_directories(dir / "resources");
  ::setenv("DIESELMPC_DATA_DIR", dir.c_str(), 1);
  EXPECT_EQ(datadir::data_dir(), fs::canonical(dir));
  EXPECT_EQ(datadir::find().how, "from $DIESELMPC_DATA_DIR");
  EXPECT_EQ(datadir::resources_dir(), fs::canonical(dir / "resources"));
  EXPECT_EQ(datadir::fmu_dir(), fs::canonical(dir) / "fmus");  // absent: named, not resolved
  ::setenv("DIESELMPC_DATA_DIR", (dir / "no_such_folder").c_str(), 1);
  try {
    datadir::find();
    FAIL() << "no error for a missing folder";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "DIESELMPC_DATA_DIR=" + (dir / "no_such_folder").string() + " is not a folder");
  }
  fs::remove_all(dir);
}

// No shipped binary carries a path of this build: the constant data (.rodata, where string literals
// live) of the command and of every product FMU holds neither the checkout's nor the build's folder.
// (Debug information, when a build has it, is not shipped data and is not looked at.)
TEST(DataDir, NoBuildPathInShippedBinaries) {
  const fs::path scratch = fs::temp_directory_path() / ("dmpc_rodata_" + std::to_string(::getpid()));
  fs::create_directories(scratch);
  std::vector<fs::path> binaries{DMPC_TEST_CLI};
  for (const char* unit : {"DieselAirpath", "EmissionsPhysics", "EmissionsNN", "HierarchicalMPC"})
    binaries.push_back(fs::path(DMPC_TEST_FMU_DIR) / unit / "binaries" / "linux64" / (std::string(unit) + ".so"));
  for (const fs::path& bin : binaries) {
    ASSERT_TRUE(fs::is_regular_file(bin)) << bin;
    const fs::path rodata = scratch / (bin.filename().string() + ".rodata");
    const std::string cmd = "objcopy -O binary --only-section=.rodata '" + bin.string() + "' '" + rodata.string() + "'";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::ifstream in(rodata, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_GT(bytes.size(), 1000u) << bin << ": no .rodata read";
    EXPECT_EQ(bytes.find(DMPC_TEST_SOURCE_DIR), std::string::npos) << bin << " names the checkout " DMPC_TEST_SOURCE_DIR;
    EXPECT_EQ(bytes.find(DMPC_TEST_BUILD_DIR), std::string::npos) << bin << " names the build " DMPC_TEST_BUILD_DIR;
  }
  fs::remove_all(scratch);
}
