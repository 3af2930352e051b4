#include "dieselmpc/observers/series_recorder.hpp"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>

namespace dieselmpc::master {

SeriesRecorder::SeriesRecorder(std::vector<std::string> columns, std::uint64_t every)
    : columns_(std::move(columns)), every_(every == 0 ? 1 : every) {}

void SeriesRecorder::started(const Execution& exe) {
  index_.clear();
  std::string source = std::move(table_.source);
  table_ = csv::Table{};
  table_.source = std::move(source);
  table_.names = {"time"};
  table_.units = {"s"};
  for (const auto& n : columns_) {
    auto i = exe.find_signal(n);
    if (!i)
      throw SimulationError("recorded signal '" + n + "' is not a signal of the execution (register it with record_series)");
    index_.push_back(*i);
    table_.names.push_back(exe.signals()[*i].name);
    table_.units.push_back(exe.signals()[*i].unit);
  }
  table_.data.assign(table_.names.size(), {});
  last_.assign(table_.names.size(), LastValue{});
  // Room for the rows of the whole run (start, every kept step, the stop time), not a doubling copy per column;
  // at most kMaxReservedValues in all, so a long run at a small step does not reserve gigabytes before its first
  // step (beyond that the columns grow as they fill); nothing for an endless run.
  const double steps = exe.step_size() > 0 ? (exe.stop_time() - exe.start_time()) / exe.step_size() : 0.0;
  if (std::isfinite(steps) && steps > 0) {
    const double cap = static_cast<double>(kMaxReservedValues / table_.data.size());
    const double rows = std::min(steps / static_cast<double>(every_) + 3.0, cap);
    for (auto& column : table_.data) column.reserve(static_cast<std::size_t>(rows));
  }
  if (!csv_file_.empty()) {
    writer_.emplace(csv_file_, table_.names, table_.units);
    writer_->set_significant_digits(digits_);
    writer_->set_flush_interval(flush_s_);
  }
  sample(exe);
}

void SeriesRecorder::stepped(const Execution& exe) {
  kept_last_ = exe.steps_done() % every_ == 0;
  if (kept_last_) sample(exe);
}

void SeriesRecorder::finished(const Execution& exe, const RunSummary&) {
  if (!table_.data.empty() && !kept_last_ && exe.time() != last_time_) sample(exe);  // always end at the stop time
  if (writer_) writer_->flush();
}

void SeriesRecorder::failed(const Execution&, const std::string&) {
  if (writer_) writer_->flush();
}

double SeriesRecorder::stored(std::size_t column, double v) {
  if (digits_ <= 0 && !writer_) return v;
  LastValue& last = last_[column];
  const std::uint64_t bits = std::bit_cast<std::uint64_t>(v);
  if (!last.valid || last.bits != bits) {
    last.valid = false;  // until the new text has read back: a throw below must not leave it paired with old bits
    // The text csv::Writer writes and the number csv::read_csv parses back from it.
    const char* end = csv::format_value(last.text, last.text + sizeof last.text, v, digits_);
    last.length = static_cast<std::uint8_t>(end - last.text);
    last.kept = v;
    if (digits_ > 0) {
      const std::string_view text(last.text, last.length);
      const std::optional<double> back = csv::parse_number(text);
      if (!back)
        throw csv::CsvError(table_.source, 0, 0, "value " + std::string(text) + " does not read back as a number");
      last.kept = *back;
    }
    last.bits = bits;
    last.valid = true;
  }
  if (writer_) {
    if (!line_.empty()) line_ += ',';
    line_.append(last.text, last.length);
  }
  return last.kept;
}

void SeriesRecorder::sample(const Execution& exe) {
  line_.clear();
  table_.data[0].push_back(stored(0, exe.time()));
  for (std::size_t k = 0; k < index_.size(); ++k) table_.data[k + 1].push_back(stored(k + 1, exe.value(index_[k])));
  if (writer_) writer_->write_formatted_row(line_);
  last_time_ = exe.time();
}

std::shared_ptr<SeriesRecorder> record_series(Execution& exe, const std::vector<std::string>& columns,
                                              std::uint64_t every) {
  for (const auto& c : columns)
    if (!exe.find_signal(c)) exe.add_signal(c);
  auto r = std::make_shared<SeriesRecorder>(columns, every);
  exe.add_observer(r);
  return r;
}

}  // namespace dieselmpc::master
