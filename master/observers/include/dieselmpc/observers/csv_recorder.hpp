// Records signals to a CSV file (names row, units row, one row per communication point), each row
// flushed as it is written so that a run that fails keeps every row up to the failure.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/algorithm/execution.hpp"
#include "dieselmpc/csv/csv_table.hpp"

namespace dieselmpc::master {

class CsvRecorder : public Observer {
public:
  // columns: signal names ("comp.var" or system ports); empty = every connected output, system
  // input and system output (all outputs when nothing is connected). every: keep one row in n.
  // Prefer record_csv(), which also registers non-output variables with the execution.
  explicit CsvRecorder(std::filesystem::path file, std::vector<std::string> columns = {}, std::uint64_t every = 1);
  // Significant digits written (default 15: readable, far below any model's accuracy; 0 = exact).
  void set_significant_digits(int digits) { digits_ = digits; }
  // Rows reach the file at least this often (default 0.2 s) and always when the run finishes or
  // fails; 0 = every row at once (only a crash of the process itself can lose the last interval).
  void set_flush_interval(double seconds) { flush_s_ = seconds; }
  void started(const Execution& exe) override;
  void stepped(const Execution& exe) override;
  void finished(const Execution& exe, const RunSummary&) override;
  void failed(const Execution& exe, const std::string&) override;
  std::size_t rows() const { return writer_ ? writer_->rows_written() : 0; }
  const std::vector<std::string>& column_names() const { return names_; }

private:
  void write(const Execution& exe);
  std::filesystem::path file_;
  std::vector<std::string> requested_, names_;
  std::vector<std::size_t> index_;
  std::uint64_t every_;
  int digits_ = 15;
  double flush_s_ = 0.2;
  std::optional<csv::Writer> writer_;
  std::vector<double> row_;
  double last_time_ = 0;
  bool wrote_last_ = false;
};

// Registers the columns with `exe` (so any variable can be recorded) and adds the recorder.
std::shared_ptr<CsvRecorder> record_csv(Execution& exe, const std::filesystem::path& file,
                                        const std::vector<std::string>& columns = {}, std::uint64_t every = 1);

}  // namespace dieselmpc::master
