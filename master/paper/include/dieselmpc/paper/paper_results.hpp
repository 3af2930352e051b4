// The paper's reported results, Tables 2-5 (Sec. 4): % change of each KPI against the baseline
// ("w/o EMPC"), carried as data so that every table we print can say what the paper found.
// Step/ramp case (Tables 2-3): EMPC-A...D. Cycles (Tables 4-5): EMPC-B, C, D on FTP and WHTC; the
// paper does not report EMPC-A on the cycles.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace dieselmpc::study {

enum class Scenario { StepRamp, Ftp, Whtc };
enum class Tuning { Baseline, A, B, C, D };
enum class Metric { CumulativeNOx, PeakNOx, AverageSoot, PeakSoot };

inline constexpr Scenario kScenarios[] = {Scenario::StepRamp, Scenario::Ftp, Scenario::Whtc};
inline constexpr Tuning kTunings[] = {Tuning::Baseline, Tuning::A, Tuning::B, Tuning::C, Tuning::D};
inline constexpr Metric kMetrics[] = {Metric::CumulativeNOx, Metric::PeakNOx, Metric::AverageSoot, Metric::PeakSoot};

std::string_view name(Scenario s);  // "step/ramp", "FTP", "WHTC"
std::string_view name(Tuning t);    // "w/o EMPC", "EMPC-A", ...
std::string_view name(Metric m);    // "Cumulative NOx", "Peak NOx", "Average soot", "Peak soot"
std::string_view unit(Metric m);    // of the KPI itself: "ppm.s", "ppm", "%", "%"
// Short identifiers for CSV column names: "cumulative_NOx", "FTP", "EMPC_A", ...
std::string_view key(Scenario s);
std::string_view key(Tuning t);
std::string_view key(Metric m);
// Codes used in the numeric CSV files: the enumerator's position (Baseline = 0, A = 1, ...).
inline int code(Scenario s) { return static_cast<int>(s); }
inline int code(Tuning t) { return static_cast<int>(t); }

struct PaperValue {
  double change_pct;      // signed: the paper's down arrow is negative
  std::string_view text;  // the magnitude as printed in the paper, e.g. "6.6059"
};
// The paper's value for one cell; nullopt where it reports none (the baseline is the reference;
// EMPC-A on the cycles is not reported).
std::optional<PaperValue> paper_change(Scenario s, Tuning t, Metric m);
// The paper's table holding (scenario, metric): 2 (step/ramp NOx), 3 (step/ramp soot), 4 (cycles
// NOx), 5 (cycles soot).
int paper_table_number(Scenario s, Metric m);

}  // namespace dieselmpc::study
