// Issue 18: crafted inputs a careless or hostile supplier could hand the master, each refused with a
// message that names the fault (and stays short), never a crash. Built here, small, from the
// fixture files.
#include <gtest/gtest.h>

#include <elf.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/check/elf_reader.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/md/xml_io.hpp"
#include "fmu_builder.hpp"
#include "dieselmpc/import/archive.hpp"
#include "ssd_text.hpp"
#include "dieselmpc/system/system.hpp"

using namespace dieselmpc::master;
using namespace dmpc_test;
namespace md = dieselmpc::md;

namespace {

std::string gain_md() {
  for (const auto& e : read_zip(fixture("Gain.fmu")))
    if (e.name == "modelDescription.xml") return e.data;
  throw std::runtime_error("Gain.fmu has no modelDescription.xml");
}

std::vector<md::Finding> findings_of(const std::string& xml) {
  return md::check_semantics(md::parse_model_description_string(xml, "crafted.xml"));
}
bool has_rule(const std::vector<md::Finding>& f, const std::string& rule) {
  for (const auto& x : f)
    if (x.rule == rule) return true;
  return false;
}

}  // namespace

// Item 1: std::regex recursed once per character; 30 000 characters overflowed the stack.
TEST(HostileInputs, LongDateTimeAndStructuredNamesAreScannedNotRecursed) {
  const std::string xml = gain_md();
  const std::string long_date = "2026-12-12T00:00:00." + std::string(30000, '5') + "Z";  // valid, fractional seconds
  auto f = findings_of(replace(xml, "generationDateAndTime=\"2026-12-12T00:00:00Z\"",
                               "generationDateAndTime=\"" + long_date + "\""));
  EXPECT_FALSE(has_rule(f, "date-time"));
  const std::string bad_date = std::string(30000, '9') + "-13-01T00:00:00Z";
  f = findings_of(replace(xml, "generationDateAndTime=\"2026-12-12T00:00:00Z\"", "generationDateAndTime=\"" + bad_date + "\""));
  ASSERT_TRUE(has_rule(f, "date-time"));
  for (const auto& x : f) EXPECT_LT(x.message.size(), 400u) << "the message quotes 30 000 characters";

  // Structured names: a 30 000-character valid one and an invalid one.
  std::string structured = replace(xml, "variableNamingConvention=\"flat\"", "variableNamingConvention=\"structured\"");
  std::string long_name = "a";
  while (long_name.size() < 30000) long_name += ".b[1,2]";
  f = findings_of(replace(structured, "name=\"u\"", "name=\"" + long_name + "\""));
  EXPECT_FALSE(has_rule(f, "naming-convention"));
  f = findings_of(replace(structured, "name=\"u\"", "name=\"" + long_name + "..x\""));
  EXPECT_TRUE(has_rule(f, "naming-convention"));
}

// The scanner against the FMI 2.0 section 2.2.9 grammar (cases written from the spec text).
TEST(HostileInputs, StructuredNameScannerFollowsTheGrammar) {
  const std::string base = replace(gain_md(), "variableNamingConvention=\"flat\"", "variableNamingConvention=\"structured\"");
  auto ok = [&](const std::string& name) {
    return !has_rule(findings_of(replace(base, "name=\"u\"", "name=\"" + name + "\"")), "naming-convention");
  };
  for (const char* good : {"x", "_x1", "a.b.c", "a[1]", "a[1,2].b[3]", "'quoted name'.z", "der(x)", "der(a.b,2)", "der(a[1])"})
    EXPECT_TRUE(ok(good)) << good;
  for (const char* bad : {"1x", "a..b", "a.", ".a", "a[]", "a[1,]", "a[x]", "der()", "der(1x)", "'open", "a b"})
    EXPECT_FALSE(ok(bad)) << bad;
}

TEST(HostileInputs, DateTimeScannerFollowsXsDateTime) {
  const std::string base = gain_md();
  auto ok = [&](const std::string& d) {
    return !has_rule(findings_of(replace(base, "generationDateAndTime=\"2026-12-12T00:00:00Z\"", "generationDateAndTime=\"" + d + "\"")),
                     "date-time");
  };
  for (const char* good : {"2024-01-31T12:00:00Z", "2024-01-31T12:00:00", "2024-01-31T23:59:59.125+05:30", "-0044-03-15T12:00:00",
                           "12024-01-31T12:00:00-12:00"})
    EXPECT_TRUE(ok(good)) << good;
  for (const char* bad : {"2024-1-31T12:00:00Z", "2024-00-31T12:00:00", "2024-01-32T12:00:00", "2024-01-31T24:00:00",
                          "2024-01-31T12:60:00", "2024-01-31 12:00:00", "2024-01-31T12:00:00.Z", "2024-01-31T12:00:00+5:00",
                          "24-01-31T12:00:00", "2024-01-31T12:00:00Zjunk"})
    EXPECT_FALSE(ok(bad)) << bad;
}

TEST(HostileInputs, OverlongAttributeIsRefusedWithItsLength) {
  try {
    md::parse_model_description_string(replace(gain_md(), "modelName=\"Gain\"", "modelName=\"" + std::string(70000, 'G') + "\""),
                                       "crafted.xml");
    FAIL() << "a 70 000-character attribute was accepted";
  } catch (const std::exception& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("attribute 'modelName' of <fmiModelDescription> is 70000 characters long"), std::string::npos) << m;
    EXPECT_LT(m.size(), 300u);
  }
}

// Item 2: offsets and counts that wrap around 2^64 must be refused, not read.
TEST(HostileInputs, ElfReaderRefusesWrappingOffsets) {
  const std::string good = read_file(crash_library());  // any real shared object of the build
  auto syms = dieselmpc::check::exported_symbols_of(good, "Gain.so");
  EXPECT_NE(std::find(syms.begin(), syms.end(), "fmi2DoStep"), syms.end());

  auto expect_refused = [](const std::string& bytes, const std::string& why) {
    try {
      dieselmpc::check::exported_symbols_of(bytes, "crafted.so");
      FAIL() << "accepted: " << why;
    } catch (const ImportError& e) {
      EXPECT_NE(std::string(e.what()).find("crafted.so: not a readable ELF64 library (" + why), std::string::npos) << e.what();
    }
  };
  Elf64_Ehdr eh;
  std::memcpy(&eh, good.data(), sizeof eh);
  {  // e_shoff + e_shnum * 64 wraps to a small number
    std::string b = good;
    Elf64_Ehdr h = eh;
    h.e_shoff = std::numeric_limits<std::uint64_t>::max() - 63;
    std::memcpy(b.data(), &h, sizeof h);
    expect_refused(b, "section table out of range");
  }
  // The .dynsym section header with sh_offset so large that sh_offset + sh_size wraps.
  for (std::size_t i = 0; i < eh.e_shnum; ++i) {
    Elf64_Shdr sh;
    const std::size_t at = eh.e_shoff + i * sizeof sh;
    std::memcpy(&sh, good.data() + at, sizeof sh);
    if (sh.sh_type != SHT_DYNSYM) continue;
    std::string b = good;
    Elf64_Shdr w = sh;
    w.sh_offset = std::numeric_limits<std::uint64_t>::max() - sh.sh_size + 2;
    std::memcpy(b.data() + at, &w, sizeof w);
    expect_refused(b, "dynamic symbol table out of range");
    b = good;
    w = sh;
    w.sh_size = std::numeric_limits<std::uint64_t>::max() - 7;  // a count far beyond the file
    std::memcpy(b.data() + at, &w, sizeof w);
    expect_refused(b, "dynamic symbol table out of range");
  }
  expect_refused(good.substr(0, 40), "no ELF header");
}

// Item 9: control characters, DEL and C1 controls in entry names.
TEST(HostileInputs, ZipEntryNamesWithControlCharactersAreRefused) {
  for (const std::string& name : {std::string("bin\x7f.so"), std::string("a\xc2\x85" "b"), std::string("a\x1b[2Jb"), std::string("new\nline")})
    EXPECT_EQ(unsafe_entry_reason(name), "control character in the entry name") << name;
  EXPECT_EQ(unsafe_entry_reason("resources/m\xc3\xbcnchen.csv"), "");  // non-ASCII letters are fine
  Scratch s;
  auto e = read_zip(fixture("Gain.fmu"));
  e.push_back({"resources/evil\x7f\x1b[1m.txt", "x"});
  write_raw_zip(s / "evil.fmu", e);
  try {
    extract_archive(s / "evil.fmu", s / "out", {});
    FAIL() << "extracted";
  } catch (const ImportError& err) {
    const std::string m = err.what();
    EXPECT_NE(m.find("control character"), std::string::npos) << m;
    EXPECT_EQ(m.find('\x1b'), std::string::npos) << "the message must not carry the escape sequence";
  }
}

// Item 8: CSV faults named, quoted input cut.
TEST(HostileInputs, CsvFaultsAreNamedAndMessagesStayShort) {
  Scratch s;
  write_file(s / "quote.csv", "time,\"v\n0,1\n");
  try {
    dieselmpc::csv::read_csv(s / "quote.csv");
    FAIL() << "unterminated quote accepted";
  } catch (const dieselmpc::csv::CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("unterminated quote"), std::string::npos) << e.what();
  }
  write_file(s / "big.csv", "time,v\n0," + std::string(1 << 20, 'x') + "\n");
  try {
    dieselmpc::csv::read_csv(s / "big.csv");
    FAIL() << "a 1 MB field accepted";
  } catch (const dieselmpc::csv::CsvError& e) {
    EXPECT_LT(std::string(e.what()).size(), 400u);
    EXPECT_NE(std::string(e.what()).find("(1048576 characters)"), std::string::npos) << e.what();
  }
  try {
    dieselmpc::csv::read_csv(s.path());
    FAIL() << "a folder accepted";
  } catch (const dieselmpc::csv::CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
}

// Item 5 (ssp.cpp float-to-int overflow) and item 8 (<ssv:Integer> for a Real).
TEST(HostileInputs, SspExponentsAndParameterTypesAreChecked) {
  Scratch s;
  for (const char* f : {"gain_integrator.ssd", "Gain.fmu", "Integrator.fmu"}) fs::copy_file(fixture(f), s / f);
  const std::string ssd = read_file(fixture("gain_integrator.ssd"));
  for (const char* m : {"1e300", "nan", "0.5"}) {
    write_file(s / "u.ssd", replace(ssd, "  <ssd:DefaultExperiment", std::string("  <ssd:Units><ssc:Unit name=\"weird\"><ssc:BaseUnit m=\"") +
                                                                        m + "\"/></ssc:Unit></ssd:Units>\n  <ssd:DefaultExperiment"));
    write_file(s / "gain.ssv", read_file(fixture("gain.ssv")));
    try {
      parse_ssd(s / "u.ssd");
      FAIL() << "BaseUnit m=" << m << " accepted";
    } catch (const SystemError& e) {
      EXPECT_NE(std::string(e.what()).find("is not a whole exponent"), std::string::npos) << e.what();
    }
  }
  write_file(s / "gain.ssv", replace(read_file(fixture("gain.ssv")), "<ssv:Real value=\"2\"/>", "<ssv:Integer value=\"2\"/>"));
  try {
    load_ssd(s / "gain_integrator.ssd");
    FAIL() << "<ssv:Integer> for a Real accepted";
  } catch (const SystemError& e) {
    EXPECT_NE(std::string(e.what()).find("given as <ssv:Integer> but the variable is Real"), std::string::npos) << e.what();
  }
}

// Item 8: +Inf was reported as "NaN" (connections) or passed on (exogenous inputs).
TEST(HostileInputs, InfiniteInputIsNamedAsSuch) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  ExecutionOptions o;
  o.stop = 0.3;
  o.step = 0.1;
  Execution exe(sys, o);
  exe.set_input("v", std::numeric_limits<double>::infinity());
  try {
    exe.run();
    FAIL() << "+Inf passed";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("+Inf on connection v -> gain.u"), std::string::npos) << e.what();
  }
}
