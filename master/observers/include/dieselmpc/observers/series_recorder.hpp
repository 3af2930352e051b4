// Keeps signals in memory as a table (csv::Table: "time" then one column per signal, with units) at the
// same communication points a CsvRecorder writes: the start, every n-th step and the end. The one place
// the KPIs of a run are taken from, live: `simulate --kpi` (KpiObserver, every step, exact values),
// `paper` and `sweep` (paper::run_one, every n-th step, rounded to the digits the run's CSV holds, so
// that the tables are those of the shipped CSV without reading it back; write_csv() writes that CSV too).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <memory>
#include <string>
#include <vector>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/csv/csv_table.hpp"

namespace dieselmpc::master {

class SeriesRecorder : public Observer {
public:
  // The values (rows x columns) reserved up front at most, 128 MiB: a WHTC at 10 ms is 180 001 rows, so up to 93
  // columns of it are reserved whole.
  static constexpr std::size_t kMaxReservedValues = std::size_t{1} << 24;
  // columns: signal names as in Execution::signals() (record_series() also registers non-outputs).
  // every: keep one row in n (the last communication point is always kept).
  explicit SeriesRecorder(std::vector<std::string> columns, std::uint64_t every = 1);
  // 0 (default): exact values. n: each value as a CSV written with n significant digits reads back
  // (csv::Writer::set_significant_digits(n), then csv::read_csv), bit for bit.
  void set_significant_digits(int digits) {
    digits_ = digits;
    for (auto& l : last_) l.valid = false;  // a kept text is in the old digits
  }
  // Names the table in errors (Table::source), e.g. the CSV file the same run writes.
  void set_source(std::string source) { table_.source = std::move(source); }
  // Also writes the rows to this CSV file, as a CsvRecorder with the same columns, digits and flush
  // interval would, byte for byte; each value is formatted once for both (call before the run starts).
  void write_csv(std::filesystem::path file, double flush_interval_s = 0.2) {
    csv_file_ = std::move(file);
    flush_s_ = flush_interval_s;
  }

  void started(const Execution& exe) override;
  void stepped(const Execution& exe) override;
  void finished(const Execution& exe, const RunSummary&) override;
  void failed(const Execution& exe, const std::string&) override;

  // The rows recorded so far (all of them once the run finished or failed).
  const csv::Table& table() const { return table_; }
  csv::Table take_table() { return std::move(table_); }
  std::size_t rows() const { return table_.rows(); }

private:
  void sample(const Execution& exe);
  // The value of column `column` (0 = time) as kept, and its text appended to line_ when a CSV is written.
  double stored(std::size_t column, double v);
  // Per column, the last value's text and kept value: a value equal (bit for bit) to the column's previous
  // one is neither formatted nor read back again (issue 16: up to 28 % of a WHTC run's values repeat, the
  // status and count columns and the held commands).
  struct LastValue {
    bool valid = false;
    std::uint64_t bits = 0;
    double kept = 0;
    std::uint8_t length = 0;
    char text[csv::kMaxValueChars];
  };
  std::vector<LastValue> last_;
  std::vector<std::string> columns_;
  std::vector<std::size_t> index_;
  std::uint64_t every_;
  int digits_ = 0;
  csv::Table table_;
  double last_time_ = 0;
  bool kept_last_ = false;
  std::filesystem::path csv_file_;
  double flush_s_ = 0.2;
  std::optional<csv::Writer> writer_;
  std::string line_;  // the row being formatted
};

// Registers the columns with `exe` (so any variable can be recorded) and adds the recorder.
std::shared_ptr<SeriesRecorder> record_series(Execution& exe, const std::vector<std::string>& columns,
                                              std::uint64_t every = 1);

}  // namespace dieselmpc::master
