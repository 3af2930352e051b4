// The live series (observers/series_recorder.hpp), from which `paper` and `sweep` take their KPIs, against the
// CSV the same run writes and read_csv reads back: the same rows, names, units and values bit for bit, at the
// paper's 10 digits and every n-th step, and exact values without a digit limit.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "fmu_builder.hpp"
#include "dieselmpc/observers/csv_recorder.hpp"
#include "dieselmpc/observers/series_recorder.hpp"
#include "dieselmpc/system/system.hpp"

using namespace dieselmpc::master;
using namespace dmpc_test;

namespace {

void expect_same_table(const dieselmpc::csv::Table& a, const dieselmpc::csv::Table& b) {
  ASSERT_EQ(a.names, b.names);
  ASSERT_EQ(a.units, b.units);
  ASSERT_EQ(a.rows(), b.rows());
  for (std::size_t c = 0; c < a.cols(); ++c)
    for (std::size_t r = 0; r < a.rows(); ++r)
      EXPECT_EQ(std::memcmp(&a.data[c][r], &b.data[c][r], sizeof(double)), 0)
          << a.names[c] << " row " << r << ": " << a.data[c][r] << " vs " << b.data[c][r];
}

}  // namespace

TEST(MasterObservers, SeriesHoldsTheRowsTheCsvReadsBackWith) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  const std::vector<std::string> columns{"v", "gain.y", "integrator.x"};
  for (const int digits : {10, 0})
    for (const std::uint64_t every : {1u, 3u}) {
      Scratch s;
      ExecutionOptions o;
      o.stop = 1.0;  // 10 steps of 0.1: with every 3, the rows at 0, 3, 6, 9 and the end
      o.step = 0.1;
      Execution exe(sys, o);
      // Values with many digits, so that rounding to 10 of them shows.
      exe.set_input("v", [](double t) { return std::sqrt(2.0) * t + std::exp(t) / 3.0; });
      auto csv = record_csv(exe, s / "run.csv", columns, every);
      csv->set_significant_digits(digits);
      auto series = record_series(exe, columns, every);
      series->set_significant_digits(digits);
      series->set_source((s / "run.csv").string());
      exe.run();
      const auto back = dieselmpc::csv::read_csv(s / "run.csv");
      EXPECT_EQ(series->table().source, back.source);
      EXPECT_EQ(series->rows(), every == 1 ? 11u : 5u);
      expect_same_table(series->table(), back);
      if (digits == 0) {  // exact: the execution's own last values
        EXPECT_EQ(series->table().column("integrator.x").back(), exe.value(*exe.find_signal("integrator.x")));
      } else {  // rounded: not the exact value (the input has more than 10 digits)
        EXPECT_NE(series->table().column("v").back(), exe.value(*exe.find_signal("v")));
      }
    }
}

std::string file_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The series writing its own CSV (what `paper` does: each value formatted once) writes the bytes a CsvRecorder
// with the same columns, digits and row choice writes, and keeps the table that file reads back as.
TEST(MasterObservers, SeriesWritesTheCsvACsvRecorderWrites) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  const std::vector<std::string> columns{"v", "gain.y", "integrator.x"};
  for (const int digits : {10, 0})
    for (const std::uint64_t every : {1u, 3u}) {
      Scratch s;
      ExecutionOptions o;
      o.stop = 1.0;
      o.step = 0.1;
      Execution exe(sys, o);
      exe.set_input("v", [](double t) { return std::sqrt(2.0) * t + std::exp(t) / 3.0; });
      auto csv = record_csv(exe, s / "recorder.csv", columns, every);
      csv->set_significant_digits(digits);
      auto series = record_series(exe, columns, every);
      series->set_significant_digits(digits);
      series->write_csv(s / "series.csv");
      exe.run();
      const std::string expected = file_bytes(s / "recorder.csv");
      EXPECT_GT(expected.size(), 100u);
      EXPECT_EQ(file_bytes(s / "series.csv"), expected) << "digits " << digits << ", every " << every;
      expect_same_table(series->table(), dieselmpc::csv::read_csv(s / "series.csv"));
    }
}

TEST(MasterObservers, SeriesNamesAnUnknownSignal) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  Execution exe(sys, {});
  exe.set_input("v", 1.0);
  exe.add_observer(std::make_shared<SeriesRecorder>(std::vector<std::string>{"gain.nonexistent"}));
  try {
    exe.run();
    FAIL() << "no error";
  } catch (const SimulationError& e) {
    EXPECT_NE(std::string(e.what()).find("'gain.nonexistent'"), std::string::npos) << e.what();
  }
}

// Repeated values (held inputs: what most status and command columns of a cycle run are) are formatted once
// and reused (issue 16); a value that differs only in its sign bit (-0 after 0) or returns after another one
// is formatted again: the same bytes as a CsvRecorder's, the same table as the file reads back.
TEST(MasterObservers, SeriesReusesTheTextOfARepeatedValueOnlyWhenItIsBitIdentical) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  const std::vector<std::string> columns{"v", "gain.y"};
  for (const int digits : {10, 0}) {
    Scratch s;
    ExecutionOptions o;
    o.stop = 1.0;
    o.step = 0.05;
    Execution exe(sys, o);
    exe.set_input("v", [](double t) {
      if (t < 0.32) return 1.0 / 3.0;
      if (t < 0.52) return -0.0;
      if (t < 0.72) return 0.0;
      return 1.0 / 3.0;
    });
    auto csv = record_csv(exe, s / "recorder.csv", columns, 1);
    csv->set_significant_digits(digits);
    auto series = record_series(exe, columns, 1);
    series->set_significant_digits(digits);
    series->write_csv(s / "series.csv");
    exe.run();
    const std::string expected = file_bytes(s / "recorder.csv");
    EXPECT_NE(expected.find("-0"), std::string::npos);
    EXPECT_EQ(file_bytes(s / "series.csv"), expected) << "digits " << digits;
    expect_same_table(series->table(), dieselmpc::csv::read_csv(s / "series.csv"));
    const auto& v = series->table().column("v");
    EXPECT_TRUE(std::signbit(v[8]) && v[8] == 0.0);  // t = 0.4: -0
    EXPECT_FALSE(std::signbit(v[12]));                // t = 0.6: +0
  }
}

// A long run at a small step reserves at most kMaxReservedValues in all up front (it once reserved every row of
// the run, here 10 million per column, before the first step), and still records every row it steps.
TEST(MasterObservers, SeriesReservesAtMostItsCapOfRowsUpFront) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  ExecutionOptions o;
  o.stop = 1e6;
  o.step = 0.1;
  Execution exe(sys, o);
  exe.set_input("v", 1.0);
  auto series = record_series(exe, {"v", "gain.y", "integrator.x"});
  exe.initialize();
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(exe.step());
  EXPECT_EQ(series->rows(), 6u);
  const auto& data = series->table().data;
  ASSERT_EQ(data.size(), 4u);  // time and the three columns
  for (const auto& column : data) {  // the cap itself: 1e7 rows would exceed it
    EXPECT_LE(column.capacity(), SeriesRecorder::kMaxReservedValues / 4);
    EXPECT_GE(column.capacity(), SeriesRecorder::kMaxReservedValues / 4);
  }
}
