#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>

#include "test_support.hpp"

namespace fmi_layer_test {
namespace {

double input(int k) { return std::cos(0.37 * k); }  // the same input the helper process uses

std::vector<char> serialize(Fmi2Library& lib, fmi2Component c, fmi2FMUstate s) {
  size_t size = 0;
  EXPECT_EQ(lib.fmi2SerializedFMUstateSize(c, s, &size), fmi2OK);
  std::vector<char> bytes(size);
  EXPECT_EQ(lib.fmi2SerializeFMUstate(c, s, bytes.data(), bytes.size()), fmi2OK);
  return bytes;
}

class FmuState : public ::testing::Test {
 protected:
  void SetUp() override {
    a = std::make_unique<Instance>(lib, sink, "a");
    ASSERT_TRUE(*a);
    ASSERT_EQ(a->set_real("T", 0.4), fmi2OK);
    a->initialize();
    run_steps(*a, 0.0, 0.05, 30, input);  // somewhere in the middle of a transient
  }
  Fmi2Library& lib = fixture_lib();
  LogSink sink;
  std::unique_ptr<Instance> a;
  static constexpr double kT0 = 30 * 0.05;
};

TEST_F(FmuState, GetSetRestoresTrajectory) {
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(lib.fmi2GetFMUstate(a->get(), &s), fmi2OK);
  const auto first = run_steps(*a, 1.5, 0.05, 40, input);
  ASSERT_EQ(lib.fmi2SetFMUstate(a->get(), s), fmi2OK) << sink.all();
  const auto again = run_steps(*a, 1.5, 0.05, 40, input);
  EXPECT_EQ(first, again);
  EXPECT_EQ(a->integer("steps"), 70);  // hidden step counter came back too
  // Overwriting an existing state object (FMI 2.0: *FMUstate != NULL is reused).
  fmi2FMUstate same = s;
  ASSERT_EQ(lib.fmi2GetFMUstate(a->get(), &same), fmi2OK);
  EXPECT_EQ(same, s);
  ASSERT_EQ(lib.fmi2FreeFMUstate(a->get(), &s), fmi2OK);
  EXPECT_EQ(lib.fmi2SetFMUstate(a->get(), s), fmi2Error);  // NULL after free
}

TEST_F(FmuState, SerializeIntoNewInstance) {
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(lib.fmi2GetFMUstate(a->get(), &s), fmi2OK);
  const auto bytes = serialize(lib, a->get(), s);
  const auto expected = run_steps(*a, 1.5, 0.05, 40, input);

  Instance b(lib, sink, "b");  // fresh: never initialized
  ASSERT_TRUE(b);
  fmi2FMUstate sb = nullptr;
  ASSERT_EQ(lib.fmi2DeSerializeFMUstate(b.get(), bytes.data(), bytes.size(), &sb), fmi2OK) << sink.all();
  ASSERT_EQ(lib.fmi2SetFMUstate(b.get(), sb), fmi2OK) << sink.all();
  EXPECT_EQ(b.real("T"), 0.4);
  EXPECT_EQ(b.real("gain_scale"), kGainScale);
  const auto got = run_steps(b, 1.5, 0.05, 40, input);
  EXPECT_EQ(expected, got);
  lib.fmi2FreeFMUstate(b.get(), &sb);
  lib.fmi2FreeFMUstate(a->get(), &s);
}

TEST_F(FmuState, SerializeIntoAnotherProcess) {
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(lib.fmi2GetFMUstate(a->get(), &s), fmi2OK);
  const auto bytes = serialize(lib, a->get(), s);
  std::filesystem::create_directories(kTempDir);
  const std::string state_file = std::string(kTempDir) + "/state_" + std::to_string(getpid()) + ".bin";
  const std::string out_file = state_file + ".out";
  {
    std::ofstream f(state_file, std::ios::binary);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  const auto expected = run_steps(*a, kT0, 0.05, 40, input);

  const std::string so = fixture_so(), guid = fixture_guid(), uri = fixture_resources_uri();
  const std::string vr_u = std::to_string(vr("u")), vr_y = std::to_string(vr("y"));
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::FILE* out = std::freopen(out_file.c_str(), "w", stdout);
    if (out == nullptr) _exit(3);
    execl(kStateHelper, kStateHelper, so.c_str(), guid.c_str(), uri.c_str(), state_file.c_str(),
          vr_u.c_str(), vr_y.c_str(), "40", "0.05", static_cast<char*>(nullptr));
    _exit(4);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0) << "helper failed";
  std::ifstream in(out_file);
  std::vector<double> got;
  std::string line;
  while (std::getline(in, line)) got.push_back(std::strtod(line.c_str(), nullptr));
  EXPECT_EQ(expected, got);
  std::filesystem::remove(state_file);
  std::filesystem::remove(out_file);
  lib.fmi2FreeFMUstate(a->get(), &s);
}

TEST_F(FmuState, CorruptedStatesAreRejected) {
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(lib.fmi2GetFMUstate(a->get(), &s), fmi2OK);
  const auto bytes = serialize(lib, a->get(), s);
  struct Case {
    const char* what;
    std::vector<char> data;
    const char* expect_in_log;
  };
  std::vector<Case> cases;
  cases.push_back({"truncated header", std::vector<char>(bytes.begin(), bytes.begin() + 10), "header"});
  cases.push_back({"truncated payload", std::vector<char>(bytes.begin(), bytes.end() - 3), "bytes but"});
  auto magic = bytes;
  magic[0] = 'X';
  cases.push_back({"wrong magic", magic, "magic"});
  auto version = bytes;
  version[8] = 99;
  cases.push_back({"future version", version, "format version 99"});
  auto flipped = bytes;
  flipped[bytes.size() - 5] ^= 0x40;
  cases.push_back({"flipped bit", flipped, "checksum"});
  for (const auto& c : cases) {
    Instance b(lib, sink, "b");
    ASSERT_TRUE(b);
    sink.clear();
    fmi2FMUstate sb = nullptr;
    EXPECT_EQ(lib.fmi2DeSerializeFMUstate(b.get(), c.data.data(), c.data.size(), &sb), fmi2Error) << c.what;
    EXPECT_EQ(sb, nullptr);
    EXPECT_TRUE(sink.contains(c.expect_in_log)) << c.what << ":\n" << sink.all();
  }
  lib.fmi2FreeFMUstate(a->get(), &s);
}

// Header layout from docs/fmu-layer.md: magic[8] version[4] header_size[4] total[8] fnv1a64[8].
std::uint64_t fnv1a64(const char* p, std::size_t n) {
  std::uint64_t h = 14695981039346656037ULL;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(p[i]);
    h *= 1099511628211ULL;
  }
  return h;
}

TEST_F(FmuState, StateOfAnotherInterfaceRejectedEvenWithValidChecksum) {
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(lib.fmi2GetFMUstate(a->get(), &s), fmi2OK);
  auto bytes = serialize(lib, a->get(), s);
  ASSERT_GT(bytes.size(), 32u + 9u + 38u);
  std::uint64_t sum = 0;
  std::memcpy(&sum, bytes.data() + 24, 8);
  ASSERT_EQ(sum, fnv1a64(bytes.data() + 32, bytes.size() - 32)) << "checksum as documented";
  // The payload starts with the GUID string item: tag, u64 length, "{...}".
  const std::string guid(bytes.data() + 32 + 9, 38);
  ASSERT_EQ(guid, fixture_guid());
  bytes[32 + 9 + 1] = bytes[32 + 9 + 1] == 'a' ? 'b' : 'a';
  sum = fnv1a64(bytes.data() + 32, bytes.size() - 32);
  std::memcpy(bytes.data() + 24, &sum, 8);
  fmi2FMUstate sb = nullptr;
  EXPECT_EQ(lib.fmi2DeSerializeFMUstate(a->get(), bytes.data(), bytes.size(), &sb), fmi2Error);
  EXPECT_TRUE(sink.contains("belongs to GUID")) << sink.all();
  lib.fmi2FreeFMUstate(a->get(), &s);
}

TEST_F(FmuState, ForeignStatePointerRejected) {
  Instance b(lib, sink, "b");
  ASSERT_TRUE(b);
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(lib.fmi2GetFMUstate(a->get(), &s), fmi2OK);
  EXPECT_EQ(lib.fmi2SetFMUstate(b.get(), s), fmi2Error);  // belongs to a, not b
  EXPECT_TRUE(sink.contains("not a state of this instance")) << sink.all();
  lib.fmi2FreeFMUstate(a->get(), &s);
}

TEST_F(FmuState, RollbackFromErrorState) {
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(lib.fmi2GetFMUstate(a->get(), &s), fmi2OK);
  const auto expected = run_steps(*a, kT0, 0.05, 10, input);
  ASSERT_EQ(lib.fmi2SetFMUstate(a->get(), s), fmi2OK);
  EXPECT_EQ(a->set_real("u", std::nan("")), fmi2Error);
  ASSERT_EQ(lib.fmi2SetFMUstate(a->get(), s), fmi2OK) << "FMI 2.0: recover from error with a saved state";
  EXPECT_EQ(run_steps(*a, kT0, 0.05, 10, input), expected);
  lib.fmi2FreeFMUstate(a->get(), &s);
}

}  // namespace
}  // namespace fmi_layer_test
