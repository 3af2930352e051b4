// `dieselmpc check`: what a strict importer checks on an FMI 2.0 Co-Simulation FMU.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/check/elf_reader.hpp"
#include "dieselmpc/import/archive.hpp"

namespace dieselmpc::check {

struct CheckOptions {
  std::filesystem::path schema_dir;  // FMI 2.0 XSD folder; empty or absent = schema check skipped (a warning)
  std::string schema_searched;       // when none was found: where `dieselmpc check` looked
  bool run = true;                   // the short run of the calling sequence
  std::optional<double> stop, step;  // of the short run (default: DefaultExperiment, 10 steps)
  int timeout_seconds = 60;          // the short run is killed (and reported) beyond this
  master::ExtractLimits limits;      // archive limits (entry size, total size, entry count)
  // Outputs that measure the host (e.g. a solver's wall-clock time) cannot repeat after an FMU state
  // restore; the replay comparison skips them. Named explicitly: nothing is skipped by guessing.
  std::vector<std::string> replay_ignore;
};

struct CheckReport {
  std::vector<std::string> errors, warnings, notes;  // each names the file and what is wrong
  bool ok() const { return errors.empty(); }
};

CheckReport check_fmu(const std::filesystem::path& fmu, const CheckOptions& options);

}  // namespace dieselmpc::check
