// Which resource files the study's FMUs carry and whether they are the source tree's: the "FMU resources"
// section of report.md (docs/study.md). An FMU packs resources/ when it is built, so after `identify` has
// rewritten resources/lpv/lpv_tables.txt and before the build has re-packed HierarchicalMPC.fmu the study
// runs the previous table, and nothing else says so. Information only: nothing here fails a study.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace dieselmpc::paper {

enum class ResourceMatch {
  Same,           // one source file of that name, same CRC-32
  Differs,        // one source file of that name, another CRC-32
  NoCounterpart,  // no source file of that name
  Several,        // several source files of that name: not compared
  NotCompared,    // no source folder to compare with, or the source file could not be read (source_error)
};

struct ResourceEntry {
  std::string entry;                  // in the archive: "resources/lpv_tables.txt"
  std::uint32_t crc32 = 0;            // as the archive's zip directory records it
  ResourceMatch match = ResourceMatch::NotCompared;
  std::filesystem::path source;       // Same, Differs: the source file, relative to the resources folder's parent
  std::uint32_t source_crc32 = 0;     // Same, Differs
  std::string source_error;           // why a single counterpart was not compared
};

struct FmuResources {
  std::filesystem::path fmu;           // the FMU file the study loads
  std::string error;                   // its archive could not be read (then no entries)
  std::vector<ResourceEntry> entries;  // its resources/ files, in archive order
};

struct ResourceProvenance {
  std::filesystem::path resources_dir;  // the source tree's resources folder ("": not compared)
  std::string resources_error;          // it could not be searched (then nothing is compared)
  std::vector<FmuResources> fmus;
  double wall_ms = 0, cpu_ms = 0;       // what taking all this cost (zip directories, source CRCs)
};

// Every FMU's resources/ entries (from its zip directory, nothing inflated) against the files of the same name
// found anywhere under resources_dir. Never throws for an unreadable archive, folder or file: it is recorded.
ResourceProvenance fmu_resource_provenance(const std::vector<std::filesystem::path>& fmus,
                                           const std::filesystem::path& resources_dir);

// The report's section: a paragraph and a Markdown table, one row per entry (and per unreadable archive).
std::string fmu_resources_markdown(const ResourceProvenance& p);

// One line for each entry that Differs, for stderr: which FMU, entry, both CRCs, and what to do.
std::vector<std::string> stale_resource_notes(const ResourceProvenance& p);

}  // namespace dieselmpc::paper
