#include "dieselmpc/paper/paper_results.hpp"

#include <stdexcept>

namespace dieselmpc::study {
namespace {

struct Entry {
  Scenario scenario;
  Tuning tuning;
  Metric metric;
  double change_pct;
  std::string_view text;
};

using S = Scenario;
using T = Tuning;
using M = Metric;

// Transcribed from the paper's LaTeX source (../shared/paper/): arrow up = +, arrow down = -.
constexpr Entry kPaper[] = {
    // Table 2: NOx, step/ramp case
    {S::StepRamp, T::A, M::CumulativeNOx, -0.780, "0.780"},
    {S::StepRamp, T::A, M::PeakNOx, -5.700, "5.700"},
    {S::StepRamp, T::B, M::CumulativeNOx, -6.695, "6.695"},
    {S::StepRamp, T::B, M::PeakNOx, -9.065, "9.065"},
    {S::StepRamp, T::C, M::CumulativeNOx, +0.395, "0.395"},
    {S::StepRamp, T::C, M::PeakNOx, -5.341, "5.341"},
    {S::StepRamp, T::D, M::CumulativeNOx, -3.033, "3.033"},
    {S::StepRamp, T::D, M::PeakNOx, -8.301, "8.301"},
    // Table 3: soot, step/ramp case
    {S::StepRamp, T::A, M::AverageSoot, +1.067, "1.067"},
    {S::StepRamp, T::A, M::PeakSoot, +0.090, "0.090"},
    {S::StepRamp, T::B, M::AverageSoot, +14.071, "14.071"},
    {S::StepRamp, T::B, M::PeakSoot, +14.946, "14.946"},
    {S::StepRamp, T::C, M::AverageSoot, -1.300, "1.300"},
    {S::StepRamp, T::C, M::PeakSoot, -6.183, "6.183"},
    {S::StepRamp, T::D, M::AverageSoot, +5.003, "5.003"},
    {S::StepRamp, T::D, M::PeakSoot, -4.765, "4.765"},
    // Table 4: NOx over the cycles (FTP / WHTC)
    {S::Ftp, T::B, M::CumulativeNOx, -9.527, "9.527"},
    {S::Whtc, T::B, M::CumulativeNOx, -38.644, "38.644"},
    {S::Ftp, T::B, M::PeakNOx, +8.374, "8.374"},
    {S::Whtc, T::B, M::PeakNOx, -33.530, "33.530"},
    {S::Ftp, T::C, M::CumulativeNOx, +4.056, "4.056"},
    {S::Whtc, T::C, M::CumulativeNOx, +2.963, "2.963"},
    {S::Ftp, T::C, M::PeakNOx, +6.6059, "6.6059"},
    {S::Whtc, T::C, M::PeakNOx, -1.649, "1.649"},
    {S::Ftp, T::D, M::CumulativeNOx, -0.451, "0.451"},
    {S::Whtc, T::D, M::CumulativeNOx, -15.378, "15.378"},
    {S::Ftp, T::D, M::PeakNOx, +10.822, "10.822"},
    {S::Whtc, T::D, M::PeakNOx, -11.615, "11.615"},
    // Table 5: soot over the cycles (FTP / WHTC)
    {S::Ftp, T::B, M::AverageSoot, +18.789, "18.789"},
    {S::Whtc, T::B, M::AverageSoot, +21.329, "21.329"},
    {S::Ftp, T::B, M::PeakSoot, +17.800, "17.800"},
    {S::Whtc, T::B, M::PeakSoot, -7.238, "7.238"},
    {S::Ftp, T::C, M::AverageSoot, -14.268, "14.268"},
    {S::Whtc, T::C, M::AverageSoot, -9.521, "9.521"},
    {S::Ftp, T::C, M::PeakSoot, -9.485, "9.485"},
    {S::Whtc, T::C, M::PeakSoot, -33.786, "33.786"},
    {S::Ftp, T::D, M::AverageSoot, -3.262, "3.262"},
    {S::Whtc, T::D, M::AverageSoot, -5.656, "5.656"},
    {S::Ftp, T::D, M::PeakSoot, -9.147, "9.147"},
    {S::Whtc, T::D, M::PeakSoot, -34.741, "34.741"},
};

}  // namespace

std::string_view name(Scenario s) {
  switch (s) {
    case S::StepRamp: return "step/ramp";
    case S::Ftp: return "FTP";
    case S::Whtc: return "WHTC";
  }
  throw std::invalid_argument("study: unknown scenario");
}

std::string_view name(Tuning t) {
  switch (t) {
    case T::Baseline: return "w/o EMPC";
    case T::A: return "EMPC-A";
    case T::B: return "EMPC-B";
    case T::C: return "EMPC-C";
    case T::D: return "EMPC-D";
  }
  throw std::invalid_argument("study: unknown tuning");
}

std::string_view name(Metric m) {
  switch (m) {
    case M::CumulativeNOx: return "Cumulative NOx";
    case M::PeakNOx: return "Peak NOx";
    case M::AverageSoot: return "Average soot";
    case M::PeakSoot: return "Peak soot";
  }
  throw std::invalid_argument("study: unknown metric");
}

std::string_view unit(Metric m) { return m == M::CumulativeNOx ? "ppm.s" : m == M::PeakNOx ? "ppm" : "%"; }

std::string_view key(Scenario s) { return s == S::StepRamp ? "step_ramp" : s == S::Ftp ? "FTP" : "WHTC"; }

std::string_view key(Tuning t) {
  constexpr std::string_view k[] = {"baseline", "EMPC_A", "EMPC_B", "EMPC_C", "EMPC_D"};
  return k[static_cast<int>(t)];
}

std::string_view key(Metric m) {
  constexpr std::string_view k[] = {"cumulative_NOx", "peak_NOx", "average_soot", "peak_soot"};
  return k[static_cast<int>(m)];
}

std::optional<PaperValue> paper_change(Scenario s, Tuning t, Metric m) {
  for (const Entry& e : kPaper)
    if (e.scenario == s && e.tuning == t && e.metric == m) return PaperValue{e.change_pct, e.text};
  return std::nullopt;
}

int paper_table_number(Scenario s, Metric m) {
  const bool nox = m == M::CumulativeNOx || m == M::PeakNOx;
  return s == S::StepRamp ? (nox ? 2 : 3) : (nox ? 4 : 5);
}

}  // namespace dieselmpc::study
