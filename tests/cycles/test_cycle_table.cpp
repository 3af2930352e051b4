// The cycle tables: the project's copies against the reference transcriptions and the published
// statistics (../shared/cycles/README.md), and every validation rule on malformed text.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <cmath>
#include <fstream>
#include <numeric>
#include <sstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/cycles/cycle_table.hpp"
#include "dieselmpc/test_support/scratch.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::cycles;
using dieselmpc::csv::CsvError;

namespace {

double mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / double(v.size()); }

// Expects parse_cycle to throw CsvError at `line` with a message containing `what`.
void expect_error(const std::string& text, std::size_t line, const std::string& what, CycleLimits lim = {}) {
  try {
    parse_cycle(text, "bad.csv", lim);
    FAIL() << "no error for:\n" << text;
  } catch (const CsvError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.csv:" + std::to_string(line)), std::string::npos) << e.what();
  }
}

const char* kHead = "time_s,speed_norm_pct,torque_norm_pct,motoring\n";

}  // namespace

TEST(CycleTable, ProjectCopiesEqualTheReference) {
  for (const char* f : {"whtc.csv", "ftp_hd.csv"}) {
    fs::path ref = fs::path(DMPC_TEST_SHARED_DIR "/cycles") / f;
    if (!fs::exists(ref)) GTEST_SKIP() << "no reference at " << ref;
    EXPECT_EQ(dieselmpc::test_support::read_text(fs::path(DMPC_TEST_CYCLES_DIR) / f), dieselmpc::test_support::read_text(ref)) << f;
  }
}

TEST(CycleTable, WhtcMatchesThePublishedStatistics) {
  CycleTable w = load_whtc(fs::path(DMPC_TEST_CYCLES_DIR) / "whtc.csv");
  ASSERT_EQ(w.size(), 1800u);
  EXPECT_EQ(w.time_s.front(), 1.0);
  EXPECT_EQ(w.time_s.back(), 1800.0);
  EXPECT_EQ(w.name, "WHTC");
  EXPECT_EQ(w.kind, CycleKind::Whtc);
  EXPECT_EQ(w.motoring_count(), 401u);
  EXPECT_EQ(w.idle_count(), 293u);
  EXPECT_NEAR(mean(w.speed_pct), 37.08, 0.005);
  std::vector<double> fired;
  for (std::size_t i = 0; i < w.size(); ++i)
    if (!w.motoring[i]) fired.push_back(w.torque_pct[i]);
  EXPECT_NEAR(mean(fired), 30.75, 0.005);
  for (std::size_t i = 0; i < w.size(); ++i) EXPECT_EQ(bool(w.motoring[i]), std::isnan(w.torque_pct[i])) << i;
}

TEST(CycleTable, FtpMatchesThePublishedStatistics) {
  CycleTable f = load_ftp(fs::path(DMPC_TEST_CYCLES_DIR) / "ftp_hd.csv");
  ASSERT_EQ(f.size(), 1199u);
  EXPECT_EQ(f.kind, CycleKind::Ftp);
  EXPECT_EQ(f.motoring_count(), 178u);
  EXPECT_EQ(f.idle_count(), 438u);
  EXPECT_NEAR(*std::min_element(f.speed_pct.begin(), f.speed_pct.end()), -2.09, 1e-12);
  EXPECT_NEAR(*std::max_element(f.speed_pct.begin(), f.speed_pct.end()), 111.91, 1e-12);
  // The schedule repeats its opening at its end: records 903..1199 equal 1..297.
  for (std::size_t i = 0; i < 297; ++i) {
    EXPECT_EQ(f.speed_pct[902 + i], f.speed_pct[i]) << i;
    EXPECT_EQ(f.motoring[902 + i], f.motoring[i]) << i;
    if (!f.motoring[i]) {
      EXPECT_EQ(f.torque_pct[902 + i], f.torque_pct[i]) << i;
    }
  }
}

TEST(CycleTable, CommentsColumnOrderAndCrlfAreAccepted) {
  CycleTable t = parse_cycle("# made by hand\r\nmotoring,time_s,torque_norm_pct,speed_norm_pct\r\n0,5,10,20\r\n1,6,,30\r\n",
                             "mem.csv");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t.time_s[1], 6.0);
  EXPECT_EQ(t.speed_pct[0], 20.0);
  EXPECT_EQ(t.torque_pct[0], 10.0);
  EXPECT_TRUE(std::isnan(t.torque_pct[1]));
  EXPECT_EQ(t.motoring[1], 1);
  EXPECT_EQ(t.name, "mem");
}

TEST(CycleTable, MalformedFilesNameFileAndLine) {
  const std::string h = kHead;
  expect_error("time_s,speed_norm_pct,torque_norm_pct\n1,0,0\n", 1, "missing column 'motoring'");
  expect_error("time_s,speed_norm_pct,torque_norm_pct,motoring,x\n", 1, "unknown column 'x'");
  expect_error(h + "1,0,0,0\n3,0,0,0\n", 3, "1 s apart");
  expect_error(h + "1,0,0,0\n1,0,0,0\n", 3, "1 s apart");
  expect_error(h + "1,0,0,0\n2,0,,0\n", 3, "not flagged motoring");
  expect_error(h + "1,0,0,0\n2,10,5,1\n", 3, "motoring record (motoring=1) with a torque");
  expect_error(h + "1,0,0,2\n", 2, "motoring flag must be 0 or 1");
  expect_error(h + "1,120,0,0\n", 2, "speed 120 % outside");
  expect_error(h + "1,-6,0,0\n", 2, "speed -6 % outside");
  expect_error(h + "1,10,100.5,0\n", 2, "torque 100.5 % outside");
  expect_error(h + "1,10,-1,0\n", 2, "torque -1 % outside");
  expect_error(h + "1,abc,0,0\n", 2, "'abc' is not a finite number");
  expect_error(h + "1,nan,0,0\n", 2, "not a finite number");
  expect_error(h + "1,0,0\n", 2, "expected 4 fields");
  expect_error(h + "# c\n1,0,0,0\n\n2,0,0,0\n4,0,0,0\n", 6, "1 s apart");
  CycleLimits lim;
  lim.expected_records = 3;
  try {
    parse_cycle(h + "1,0,0,0\n", "short.csv", lim, "WHTC");
    FAIL();
  } catch (const CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("expected 3 records for WHTC, found 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_cycle(h, "empty.csv"), CsvError);
  EXPECT_THROW(load_cycle("/nonexistent/whtc.csv"), CsvError);
}
