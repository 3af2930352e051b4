#include <unistd.h>

#include "dieselmpc/fmu/resource_uri.hpp"
#include "test_support.hpp"

namespace fmi_layer_test {
namespace {

using dieselmpc::fmu::resource_dir_from_uri;
using dieselmpc::fmu::ResourceUriError;

TEST(ResourceUri, FormsImportersSend) {
  EXPECT_EQ(resource_dir_from_uri("file:///opt/fmu/resources/"), "/opt/fmu/resources");  // fmusim
  EXPECT_EQ(resource_dir_from_uri("file:///opt/fmu/resources"), "/opt/fmu/resources");   // FMPy
  EXPECT_EQ(resource_dir_from_uri("file:/opt/fmu/resources"), "/opt/fmu/resources");
  EXPECT_EQ(resource_dir_from_uri("file://localhost/opt/fmu/resources/"), "/opt/fmu/resources");
  EXPECT_EQ(resource_dir_from_uri("FILE:///opt/x"), "/opt/x");
  EXPECT_EQ(resource_dir_from_uri("/opt/fmu/resources/"), "/opt/fmu/resources");
  // FMI Library: file:// + percent-encoded absolute path.
  EXPECT_EQ(resource_dir_from_uri("file:///tmp/my%20fmu/res%25ources%2Fsub"), "/tmp/my fmu/res%ources/sub");
  EXPECT_EQ(resource_dir_from_uri("file://%2Ftmp%2Fa"), "/tmp/a") << "host-less, fully encoded";
  EXPECT_EQ(resource_dir_from_uri("file:///tmp/%C3%A4"), "/tmp/\xC3\xA4");  // UTF-8 'a umlaut'
}

TEST(ResourceUri, Rejections) {
  EXPECT_THROW(resource_dir_from_uri("http://example.com/resources"), ResourceUriError);
  EXPECT_THROW(resource_dir_from_uri("file://server/share/resources"), ResourceUriError);
  EXPECT_THROW(resource_dir_from_uri("file:relative/path"), ResourceUriError);
  EXPECT_THROW(resource_dir_from_uri("relative/path"), ResourceUriError);
  EXPECT_THROW(resource_dir_from_uri("file:///tmp/bad%zzescape"), ResourceUriError);
  EXPECT_THROW(resource_dir_from_uri("file:///tmp/trailing%2"), ResourceUriError);
  EXPECT_THROW(resource_dir_from_uri("file:///tmp/nul%00byte"), ResourceUriError);
  try {
    resource_dir_from_uri("file://server/x");
    FAIL();
  } catch (const ResourceUriError& e) {
    EXPECT_NE(std::string(e.what()).find("server"), std::string::npos) << e.what();
  }
}

// The decoded path really reaches the unit: the fixture reads resources/fixture_lag.txt.
void expect_instance_reads_resources(const std::string& uri) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink, "res", uri);
  ASSERT_TRUE(inst) << uri << "\n" << sink.all();
  inst.initialize();
  EXPECT_EQ(inst.real("gain_scale"), kGainScale) << uri;
}

std::string percent_encode_all(const std::string& path) {
  std::string out;
  char buf[4];
  for (unsigned char c : path) {
    if (std::isalnum(c)) {
      out.push_back(static_cast<char>(c));
    } else {
      std::snprintf(buf, sizeof buf, "%%%02X", c);
      out += buf;
    }
  }
  return out;
}

TEST(ResourceLocation, InstanceAcceptsEveryForm) {
  const std::string dir = fixture_resources_dir();
  expect_instance_reads_resources("file://" + dir + "/");
  expect_instance_reads_resources("file://" + dir);
  expect_instance_reads_resources("file:" + dir);
  expect_instance_reads_resources("file:" + dir + "/");
  expect_instance_reads_resources("file://localhost" + dir);
  expect_instance_reads_resources("file://" + percent_encode_all(dir));
}

TEST(ResourceLocation, PathWithSpacesAndPercent) {
  const std::string dir = std::string(kTempDir) + "/res " + std::to_string(getpid()) + " 100%";
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(fixture_resources_dir() + "/fixture_lag.txt", dir + "/fixture_lag.txt",
                             std::filesystem::copy_options::overwrite_existing);
  std::string encoded;
  for (char c : dir) {
    if (c == ' ') encoded += "%20";
    else if (c == '%') encoded += "%25";
    else encoded += c;
  }
  expect_instance_reads_resources("file://" + encoded + "/");
  std::filesystem::remove_all(dir);
}

TEST(ResourceLocation, BadLocationRefusedAtInstantiate) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink, "res", "http://example.com/fmu/resources");
  EXPECT_FALSE(inst);
  EXPECT_TRUE(sink.contains("http://example.com")) << sink.all();
}

TEST(ResourceLocation, MissingResourceFileIsAClearError) {
  auto& lib = fixture_lib();
  LogSink sink;
  Instance inst(lib, sink, "res", "file:///nonexistent/dir/resources");
  ASSERT_TRUE(inst);  // the location is only read when the unit needs it
  ASSERT_EQ(lib.fmi2SetupExperiment(inst.get(), fmi2False, 0, 0, fmi2False, 0), fmi2OK);
  EXPECT_EQ(lib.fmi2EnterInitializationMode(inst.get()), fmi2Error);
  EXPECT_TRUE(sink.contains("/nonexistent/dir/resources/fixture_lag.txt")) << sink.all();
}

}  // namespace
}  // namespace fmi_layer_test
