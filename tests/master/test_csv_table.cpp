#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/test_support/scratch.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::csv;

namespace {
// `text` as a file in this binary's scratch folder (removed at exit).
fs::path temp_file(const std::string& name, const std::string& text) {
  static const dieselmpc::test_support::Scratch scratch("dmpc_csv_test");
  fs::path p = scratch / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}
}  // namespace

TEST(MasterCsv, ReadsHeaderUnitsAndNumbers) {
  auto t = parse_csv("# made by hand\ntime,p_im,\"a,b\"\ns,[kPa],-\n0,101.3,1e-3\n0.5,+2,-inf\n", "mem.csv");
  ASSERT_EQ(t.cols(), 3u);
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.names[2], "a,b");
  EXPECT_EQ(t.unit("p_im"), "kPa");
  EXPECT_EQ(t.unit("a,b"), "");
  EXPECT_EQ(t.unit("time"), "s");
  EXPECT_DOUBLE_EQ(t.column("p_im")[0], 101.3);
  EXPECT_DOUBLE_EQ(t.column("p_im")[1], 2.0);
  EXPECT_DOUBLE_EQ(t.column("a,b")[0], 1e-3);
  EXPECT_TRUE(std::isinf(t.column("a,b")[1]) && t.column("a,b")[1] < 0);
}

TEST(MasterCsv, NoUnitRowWhenAllNumeric) {
  auto t = parse_csv("t,x\r\n0,1\r\n1,nan\r\n", "m.csv");
  EXPECT_EQ(t.rows(), 2u);
  EXPECT_TRUE(std::isnan(t.data[1][1]));
  EXPECT_EQ(t.units[0], "");
}

TEST(MasterCsv, ErrorsNameFileLineColumn) {
  try {
    parse_csv("t,x\n0,1\n1,abc\n", "in.csv");
    FAIL();
  } catch (const CsvError& e) {
    EXPECT_EQ(e.line(), 3u);
    EXPECT_EQ(e.column(), 2u);
    EXPECT_NE(std::string(e.what()).find("in.csv:3:2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'x'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_csv("t,x\n0,1,2\n", "a"), CsvError);
  EXPECT_THROW(parse_csv("t,t\n0,1\n", "a"), CsvError);
  EXPECT_THROW(parse_csv("t,x\n0,\n", "a"), CsvError);
  EXPECT_THROW(parse_csv("", "a"), CsvError);
  EXPECT_THROW(parse_csv("t,x\n0,abc\n", "a"), CsvError);  // a typo is not a unit row
  EXPECT_EQ(parse_csv("t,x\ns,1\n0,1\n", "a").units[1], "1");
  EXPECT_THROW(parse_csv("t,x\n0,1\n0,1e999\n", "a"), CsvError);
  EXPECT_THROW(read_csv("/nonexistent/file.csv"), CsvError);
  auto t = parse_csv("t,x\n0,1\n", "a");
  EXPECT_THROW(t.index("y"), CsvError);
}

TEST(MasterCsv, SidecarUnits) {
  auto p = temp_file("side.csv", "time,N_e\n0,800\n");
  std::ofstream(p.string() + ".units") << "N_e,rpm\ntime,s\n";
  auto t = read_csv(p);
  EXPECT_EQ(t.unit("N_e"), "rpm");
  EXPECT_EQ(t.unit("time"), "s");
  std::ofstream(p.string() + ".units") << "bogus,rpm\n";
  EXPECT_THROW(read_csv(p), CsvError);
}

TEST(MasterCsv, WriterRoundTripsExactly) {
  fs::path p = temp_file("w.csv", "");
  Table t;
  t.source = "x";
  t.add_column("time", "s", {0.0, 0.1, 1.0 / 3.0});
  t.add_column("y, odd", "", {1e-300, -2.5, 6.02214076e23});
  EXPECT_THROW(t.add_column("z", "", {1.0}), CsvError);
  write_csv(p, t, {"written by a test"});
  auto r = read_csv(p);
  ASSERT_EQ(r.rows(), 3u);
  for (std::size_t c = 0; c < 2; ++c)
    for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(r.data[c][i], t.data[c][i]);
  EXPECT_EQ(r.names[1], "y, odd");
  EXPECT_EQ(r.unit("time"), "s");
}

TEST(MasterCsv, WriterFlushesEachRow) {
  fs::path p = temp_file("f.csv", "");
  Writer w(p, {"a", "b"});
  double row[2] = {1, 2};
  w.write_row(row);
  // Read while the writer is still open: the row must already be on disk.
  auto r = read_csv(p);
  EXPECT_EQ(r.rows(), 1u);
  double bad[1] = {1};
  EXPECT_THROW(w.write_row(bad), CsvError);
}

TEST(MasterCsv, WriterBatchesWithAFlushInterval) {
  fs::path p = temp_file("b.csv", "");
  {
    Writer w(p, {"a"});
    w.set_flush_interval(3600.0);
    double row[1] = {1};
    w.write_row(row);
    w.write_row(row);
    EXPECT_EQ(read_csv(p).rows(), 0u);  // batched: only the header is on disk
    w.flush();
    EXPECT_EQ(read_csv(p).rows(), 2u);
    w.write_row(row);
  }  // the destructor flushes the rest
  EXPECT_EQ(read_csv(p).rows(), 3u);
}
