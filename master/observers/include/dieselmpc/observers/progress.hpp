// Progress with ETA on a terminal (quiet otherwise), and the run summary line.
#pragma once

#include <chrono>
#include <cstdio>
#include <string>

#include "dieselmpc/algorithm/execution.hpp"

namespace dieselmpc::master {

class ProgressObserver : public Observer {
public:
  // Draws only when `out` is a terminal (or force is set); at most five redraws per second.
  explicit ProgressObserver(std::FILE* out = stderr, bool force = false);
  void started(const Execution& exe) override;
  void stepped(const Execution& exe) override;
  void finished(const Execution& exe, const RunSummary&) override;
  void failed(const Execution& exe, const std::string&) override;
  bool active() const { return active_; }

private:
  void draw(const Execution& exe, bool final);
  std::FILE* out_;
  bool active_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point last_draw_{};
};

// "1000 steps, 10 s simulated in 0.052 s (real-time factor 192), 0 retries"
std::string format_summary(const RunSummary& s);

}  // namespace dieselmpc::master
