#include "dieselmpc/observers/csv_recorder.hpp"

namespace dieselmpc::master {

CsvRecorder::CsvRecorder(std::filesystem::path file, std::vector<std::string> columns, std::uint64_t every)
    : file_(std::move(file)), requested_(std::move(columns)), every_(every == 0 ? 1 : every) {}

void CsvRecorder::started(const Execution& exe) {
  const auto& sig = exe.signals();
  if (requested_.empty()) {
    for (std::size_t i = 0; i < sig.size(); ++i)
      if (sig[i].connected) index_.push_back(i);
    if (index_.empty())
      for (std::size_t i = 0; i < sig.size(); ++i) index_.push_back(i);
  } else {
    for (const auto& n : requested_) {
      auto i = exe.find_signal(n);
      if (!i) throw SimulationError(file_.string() + ": recorded column '" + n + "' is not a signal of the execution "
                                    "(use record_csv() to register non-output variables)");
      index_.push_back(*i);
    }
  }
  std::vector<std::string> units{"s"};
  names_ = {"time"};
  for (std::size_t i : index_) {
    names_.push_back(sig[i].name);
    units.push_back(sig[i].unit);
  }
  writer_.emplace(file_, names_, units);
  writer_->set_significant_digits(digits_);
  writer_->set_flush_interval(flush_s_);
  row_.resize(names_.size());
  write(exe);
}

void CsvRecorder::write(const Execution& exe) {
  row_[0] = exe.time();
  for (std::size_t k = 0; k < index_.size(); ++k) row_[k + 1] = exe.value(index_[k]);
  writer_->write_row(row_);
  last_time_ = exe.time();
}

void CsvRecorder::stepped(const Execution& exe) {
  wrote_last_ = exe.steps_done() % every_ == 0;
  if (wrote_last_) write(exe);
}

void CsvRecorder::finished(const Execution& exe, const RunSummary&) {
  if (writer_ && !wrote_last_ && exe.time() != last_time_) write(exe);  // always end at the stop time
  if (writer_) writer_->flush();
}

void CsvRecorder::failed(const Execution&, const std::string&) {
  if (writer_) writer_->flush();
}

std::shared_ptr<CsvRecorder> record_csv(Execution& exe, const std::filesystem::path& file,
                                        const std::vector<std::string>& columns, std::uint64_t every) {
  for (const auto& c : columns)
    if (!exe.find_signal(c)) exe.add_signal(c);
  auto r = std::make_shared<CsvRecorder>(file, columns, every);
  exe.add_observer(r);
  return r;
}

}  // namespace dieselmpc::master
