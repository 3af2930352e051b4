#include "dieselmpc/paper/fmu_resources.hpp"

#include <chrono>
#include <iomanip>
#include <map>
#include <optional>
#include <sstream>
#include <system_error>

#include "dieselmpc/common/cpu_time.hpp"
#include "dieselmpc/common/file_crc32.hpp"
#include "dieselmpc/import/archive.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::paper {

namespace {

// "x/resources/" and "x/resources" alike: the folder itself, so that its parent is the repository's root.
fs::path without_trailing_separator(const fs::path& dir) {
  fs::path d = dir.lexically_normal();
  return d.has_filename() ? d : d.parent_path();
}

// Every regular file under `dir`, by file name. Throws std::filesystem_error when the folder cannot be read.
std::map<std::string, std::vector<fs::path>> files_by_name(const fs::path& dir) {
  std::map<std::string, std::vector<fs::path>> out;
  for (const auto& f : fs::recursive_directory_iterator(dir, fs::directory_options::skip_permission_denied))
    if (f.is_regular_file()) out[f.path().filename().string()].push_back(f.path());
  return out;
}

// Markdown cell text: a '|' in a message would end the cell.
struct Cell {
  const std::string& text;
};
std::ostream& operator<<(std::ostream& os, Cell c) {
  for (char ch : c.text) {
    if (ch == '|') os << '\\';
    os << ch;
  }
  return os;
}

}  // namespace

ResourceProvenance fmu_resource_provenance(const std::vector<fs::path>& fmus, const fs::path& resources_dir) {
  const auto wall0 = std::chrono::steady_clock::now();
  const double cpu0 = thread_cpu_seconds();
  ResourceProvenance p;
  p.resources_dir = resources_dir.empty() ? fs::path() : without_trailing_separator(resources_dir);
  std::optional<std::map<std::string, std::vector<fs::path>>> sources;
  if (!p.resources_dir.empty()) {
    try {
      sources = files_by_name(p.resources_dir);
    } catch (const std::exception& e) {
      p.resources_error = e.what();
    }
  }
  std::map<fs::path, std::uint32_t> source_crcs;  // each source file read once, however many FMUs carry it
  for (const auto& fmu : fmus) {
    FmuResources f{fmu, {}, {}};
    std::vector<master::ArchiveEntry> listed;
    try {
      listed = master::list_resource_entries(fmu);
    } catch (const std::exception& e) {
      f.error = e.what();
    }
    for (const auto& a : listed) {
      ResourceEntry r{a.name, a.crc32, ResourceMatch::NotCompared, {}, 0, {}};
      if (sources) {
        const auto it = sources->find(fs::path(a.name).filename().string());
        if (it == sources->end()) {
          r.match = ResourceMatch::NoCounterpart;
        } else if (it->second.size() > 1) {
          r.match = ResourceMatch::Several;
        } else {
          const fs::path& file = it->second.front();
          r.source = file.lexically_relative(p.resources_dir.parent_path());
          try {
            auto [at, fresh] = source_crcs.try_emplace(file, 0);
            if (fresh) at->second = file_crc32(file);
            r.source_crc32 = at->second;
            r.match = r.source_crc32 == r.crc32 ? ResourceMatch::Same : ResourceMatch::Differs;
          } catch (const std::exception& e) {
            source_crcs.erase(file);
            r.source_error = e.what();
          }
        }
      }
      f.entries.push_back(std::move(r));
    }
    p.fmus.push_back(std::move(f));
  }
  p.wall_ms = 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  p.cpu_ms = 1e3 * (thread_cpu_seconds() - cpu0);
  return p;
}

std::string fmu_resources_markdown(const ResourceProvenance& p) {
  std::ostringstream os;
  os << "The resource files each FMU carries (packed into it when it was built) against the files of the same name under ";
  if (p.resources_dir.empty())
    os << "no source resources folder (none given: not compared)";
  else
    os << "`" << p.resources_dir.string() << "`";
  if (!p.resources_error.empty()) os << " (not compared: the folder could not be searched: " << p.resources_error << ")";
  os << ". A resource that DIFFERS was most likely packed before its source file changed (e.g. `dieselmpc identify` "
        "rewrote the LPV table and the build has not re-packed HierarchicalMPC.fmu): the runs used the FMU's copy. "
        "CRC-32 as `unzip -v` shows it; read from the zip directories in "
     << std::fixed << std::setprecision(1) << p.wall_ms << " ms wall, " << p.cpu_ms << " ms CPU.\n\n"
     << "| FMU | resource | CRC-32 | source tree's file | |\n| --- | --- | --- | --- | --- |\n";
  for (const auto& f : p.fmus) {
    const std::string fmu = f.fmu.string();
    if (!f.error.empty()) {
      os << "| `" << Cell{fmu} << "` | archive not read: " << Cell{f.error} << " | | | |\n";
      continue;
    }
    if (f.entries.empty()) os << "| `" << Cell{fmu} << "` | (no resources/ files) | | | |\n";
    for (const auto& r : f.entries) {
      const std::string source = r.source.string();
      os << "| `" << Cell{fmu} << "` | `" << Cell{r.entry} << "` | " << crc32_hex(r.crc32) << " | ";
      switch (r.match) {
        case ResourceMatch::Same: os << "`" << Cell{source} << "` | same |"; break;
        case ResourceMatch::Differs: os << "`" << Cell{source} << "` (" << crc32_hex(r.source_crc32) << ") | **DIFFERS** |"; break;
        case ResourceMatch::NoCounterpart: os << "no counterpart | |"; break;
        case ResourceMatch::Several: os << "several, not compared | |"; break;
        case ResourceMatch::NotCompared:
          if (r.source_error.empty())
            os << "not compared | |";
          else
            os << "not read: " << Cell{r.source_error} << " | |";
          break;
      }
      os << "\n";
    }
  }
  return os.str();
}

std::vector<std::string> stale_resource_notes(const ResourceProvenance& p) {
  std::vector<std::string> out;
  for (const auto& f : p.fmus)
    for (const auto& r : f.entries)
      if (r.match == ResourceMatch::Differs)
        out.push_back(f.fmu.string() + " carries " + r.entry + " (crc32 " + crc32_hex(r.crc32) + "), " + r.source.string() +
                      " is " + crc32_hex(r.source_crc32) +
                      ": an FMU built before the file changed? Rebuild (cmake --build build), or ignore if the FMU is "
                      "meant to differ");
  return out;
}

}  // namespace dieselmpc::paper
