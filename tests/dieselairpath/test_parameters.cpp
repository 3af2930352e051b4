#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "common.hpp"
#include "dieselmpc/dieselairpath/errors.hpp"
#include "dieselmpc/dieselairpath/fuel_maps.hpp"
#include "dieselmpc/dieselairpath/smoke_limiter.hpp"

namespace dieselmpc::airpath {
namespace {

std::string shipped_text() {
  std::ifstream f(test::resource("engine_parameters.txt"));
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

std::string replace_line(const std::string& text, const std::string& name, const std::string& new_line) {
  std::istringstream in(text);
  std::string line, out;
  while (std::getline(in, line)) {
    if (line.rfind(name + " ", 0) == 0) line = new_line;
    out += line + "\n";
  }
  return out;
}

std::string error_of(const std::string& text) {
  try {
    parse_parameters(text, "params.txt");
  } catch (const ResourceFileError& e) {
    return e.what();
  }
  return "";
}

TEST(AirpathParameters, ShippedFileHasTheSection3Values) {
  const Parameters& p = test::params();
  EXPECT_DOUBLE_EQ(p.p_amb, 101111.3415);
  EXPECT_DOUBLE_EQ(p.V_d, 0.01274);
  EXPECT_DOUBLE_EQ(p.c_wPhi3, 29.646172);
  EXPECT_DOUBLE_EQ(p.Q_c12, -2.4823201);
  EXPECT_DOUBLE_EQ(p.tau_degr, 0.065);
  EXPECT_DOUBLE_EQ(p.u_vgt_min_pct, 20);
  EXPECT_DOUBLE_EQ(p.rho_fuel, 832);
}

TEST(AirpathParameters, ErrorsNameFileLineAndWhat) {
  const std::string t = shipped_text();
  std::string e = error_of(replace_line(t, "V_im", "V_im 0.022 L"));
  EXPECT_NE(e.find("params.txt:"), std::string::npos) << e;
  EXPECT_NE(e.find("unit 'L', expected 'm3'"), std::string::npos) << e;
  e = error_of(replace_line(t, "V_im", "V_im abc m3"));
  EXPECT_NE(e.find("is not a number"), std::string::npos) << e;
  e = error_of(replace_line(t, "V_im", "V_im nan m3"));
  EXPECT_NE(e.find("not finite"), std::string::npos) << e;
  e = error_of(replace_line(t, "V_im", "V_im -1 m3"));
  EXPECT_NE(e.find("must be positive"), std::string::npos) << e;
  e = error_of(replace_line(t, "V_im", "V_im"));
  EXPECT_NE(e.find("expected '<name> <value> <unit>'"), std::string::npos) << e;
  e = error_of(replace_line(t, "V_im", ""));
  EXPECT_NE(e.find("missing parameters: V_im"), std::string::npos) << e;
  e = error_of(t + "V_im 0.022 m3\n");
  EXPECT_NE(e.find("given twice"), std::string::npos) << e;
  e = error_of(t + "V_xx 0.022 m3\n");
  EXPECT_NE(e.find("unknown parameter 'V_xx'"), std::string::npos) << e;
  e = error_of(replace_line(t, "u_vgt_min", "u_vgt_min 120 %"));
  EXPECT_NE(e.find("u_vgt_min must be below u_vgt_max"), std::string::npos) << e;
  // Line numbers point at the offending line.
  const std::string with_bad = "# comment\n\nV_im 1 furlong\n";
  EXPECT_NE(error_of(with_bad).find("params.txt:3:"), std::string::npos) << error_of(with_bad);
}

TEST(AirpathParameters, MissingFileIsAClearError) {
  try {
    load_parameters("/nonexistent/engine.txt");
    FAIL() << "no exception";
  } catch (const ResourceFileError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/engine.txt"), std::string::npos);
  }
}

// Issue 18: parameter_file / fuel_map_file set to a device or a folder: a bounded read and a
// message, not reading until memory runs out.
TEST(AirpathParameters, DeviceOrFolderIsRefusedWithABoundedRead) {
  try {
    load_parameters("/dev/zero");
    FAIL() << "/dev/zero accepted";
  } catch (const ResourceFileError& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/zero: more than"), std::string::npos) << e.what();
  }
  try {
    load_parameters("/tmp");
    FAIL() << "a folder accepted";
  } catch (const ResourceFileError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
  try {
    FuelSystemMaps::load("/dev/zero", 830.0);
    FAIL() << "/dev/zero accepted as fuel maps";
  } catch (const ResourceFileError& e) {
    EXPECT_NE(std::string(e.what()).find("more than"), std::string::npos) << e.what();
  }
  try {
    SmokeLimiterMap::load("/dev/zero");
    FAIL() << "/dev/zero accepted as a smoke-limiter map";
  } catch (const ResourceFileError& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/zero: more than"), std::string::npos) << e.what();
  }
  try {
    SmokeLimiterMap::load("/tmp");
    FAIL() << "a folder accepted as a smoke-limiter map";
  } catch (const ResourceFileError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace dieselmpc::airpath
