#include "dieselmpc/observers/progress.hpp"

#include <unistd.h>

#include <cmath>
#include <sstream>

namespace dieselmpc::master {

ProgressObserver::ProgressObserver(std::FILE* out, bool force)
    : out_(out), active_(force || (out && ::isatty(::fileno(out)))) {}

void ProgressObserver::started(const Execution& exe) {
  if (active_) draw(exe, false);
}

void ProgressObserver::stepped(const Execution& exe) {
  if (!active_) return;
  auto now = std::chrono::steady_clock::now();
  if (now - last_draw_ < std::chrono::milliseconds(200)) return;
  draw(exe, false);
}

void ProgressObserver::draw(const Execution& exe, bool final) {
  last_draw_ = std::chrono::steady_clock::now();
  const double span = exe.stop_time() - exe.start_time();
  const double done = span > 0 ? (exe.time() - exe.start_time()) / span : 1.0;
  const double wall = exe.wall_seconds();
  char eta[64] = "";
  if (!final && done > 0.0 && done < 1.0) std::snprintf(eta, sizeof eta, "  ETA %.1f s", wall * (1.0 - done) / done);
  std::fprintf(out_, "\r  %5.1f%%  t = %.6g / %.6g s  wall %.1f s%s   ", 100.0 * done, exe.time(), exe.stop_time(), wall, eta);
  if (final) std::fprintf(out_, "\n");
  std::fflush(out_);
  drawn_ = true;
}

void ProgressObserver::finished(const Execution& exe, const RunSummary&) {
  if (active_) draw(exe, true);
}

void ProgressObserver::failed(const Execution& exe, const std::string&) {
  if (active_ && drawn_) draw(exe, true);
}

std::string format_summary(const RunSummary& s) {
  std::ostringstream os;
  os.precision(6);
  os << s.steps << " steps, " << (s.end_time - s.start_time) << " s simulated in " << s.wall_seconds
     << " s wall (real-time factor " << s.real_time_factor << "), " << s.retries << " retries";
  return os.str();
}

}  // namespace dieselmpc::master
