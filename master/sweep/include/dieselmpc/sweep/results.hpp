// The sweep's folder: the manifest (which runs, of which spec and binary) and one result file per run.
//
//   DIR/manifest.tsv            header lines (spec, spec_hash, binary, binary_hash, fmu_dir, ...), then one
//                               row per run: id, scenario, tuning, seed, point, swept values
//   DIR/results/<id>.result     one run's outcome: status, error, parameters, KPIs, timings; written to a
//                               temporary name and renamed, and closed by a checksum line, so a file is
//                               either whole or detected as broken
//   DIR/series/<id>.csv         the run's time series (written only with keep_series; KPIs come from memory)
//
// A result counts as done only when it parses, its checksum matches, its id, spec hash and binary hash
// are the manifest's, its status is ok and it has every output KPI. Anything else is rerun.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/kpi/named.hpp"
#include "dieselmpc/sweep/sweep.hpp"

namespace dieselmpc::sweep {

inline constexpr const char* kResultFormat = "dieselmpc-sweep-result 1";
inline constexpr const char* kManifestFormat = "dieselmpc-sweep-manifest 1";

struct RunResultFile {
  std::string id, spec_hash, binary_hash;
  std::string scenario, tuning;
  std::optional<std::int64_t> seed;
  std::size_t point = 0;
  std::vector<std::pair<std::string, std::string>> parameters;  // every value set, in order
  bool ok = false;
  std::string error;                  // when failed: what and where
  std::vector<kpi::NamedValue> kpis;  // the spec's outputs, when ok
  double wall_s = 0, cpu_s = 0;       // the run itself (simulation, KPIs); cpu: this thread
  std::string host, engine;
};

std::filesystem::path manifest_file(const std::filesystem::path& dir);
std::filesystem::path result_file(const std::filesystem::path& dir, const std::string& id);
std::filesystem::path series_scratch_file(const std::filesystem::path& dir, const std::string& id);

// Writes DIR/manifest.tsv, or checks the one there: a manifest of another spec or binary is an error
// (results of different sweeps never mix: use another folder).
void write_or_check_manifest(const Sweep& sweep, const std::filesystem::path& dir);

struct ManifestHeader {
  std::filesystem::path spec, binary, fmu_dir, calibration_dir;
  std::string spec_hash, binary_hash, spec_text_hash;
  std::vector<std::string> ids;  // the runs, in manifest order
};
ManifestHeader read_manifest(const std::filesystem::path& dir);

// Atomic: written beside the target and renamed over it.
void write_result(const std::filesystem::path& dir, const RunResultFile& r);

// Reads and checks a result file; nullopt with `why` when it is missing or broken (not whole, checksum,
// wrong id). Checks against the manifest's hashes are check_result's.
std::optional<RunResultFile> read_result(const std::filesystem::path& file, std::string& why);

enum class RunState { Done, Failed, Missing, Invalid };
struct RunStatus {
  std::string id;
  RunState state = RunState::Missing;
  std::string why;                      // Failed: the run's error; Invalid: what is wrong with the file
  std::optional<RunResultFile> result;  // Done and Failed
};
// The state of every run of the manifest: done (checked), failed (with its error), missing, invalid.
std::vector<RunStatus> scan(const std::filesystem::path& dir, const ManifestHeader& m, const std::vector<std::string>& outputs);

}  // namespace dieselmpc::sweep
