// Safe extraction of an FMU archive (a zip file) into a private per-run cache folder.
#pragma once

#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace dieselmpc::master {

class ImportError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

struct ExtractLimits {
  std::uint64_t max_entry_bytes = 1ull << 30;  // 1 GiB uncompressed per entry
  std::uint64_t max_total_bytes = 4ull << 30;  // 4 GiB uncompressed in all
  std::uint64_t max_entries = 100000;
};

// A folder that is removed (recursively) when the object dies, unless keep() was called.
class TempDir {
public:
  // Creates a fresh folder "<parent>/<prefix>XXXXXX" (parent defaults to $TMPDIR or /tmp).
  explicit TempDir(const std::string& prefix = "dieselmpc-", std::filesystem::path parent = {});
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  void keep();

private:
  std::filesystem::path path_;
  bool keep_ = false;
};

// Removes the folder of every TempDir still alive in this process. For an exit path that skips the
// destructors (the master's exit() handler ends with _exit): without it the extracted FMUs stay behind.
void remove_live_temp_dirs() noexcept;

// Checks one archive entry name; returns the reason it is unsafe, or "" when it is fine.
// Rejected: empty names, absolute paths (also "C:" drive forms), backslashes, "." or ".." components,
// NUL or control characters.
std::string unsafe_entry_reason(const std::string& name);

// Extracts `archive` into `destination` (an existing, empty folder). Rejects, naming the entry:
// unsafe names (see above), symbolic links, duplicate names, entries (or a total) beyond the
// limits (checked on the bytes actually inflated, so a forged size in the header does not help),
// and encrypted entries. On error the partly extracted files stay in `destination` for the caller
// to remove with it.
void extract_archive(const std::filesystem::path& archive, const std::filesystem::path& destination,
                     const ExtractLimits& limits = {});

// One file entry of an archive as its central directory records it.
struct ArchiveEntry {
  std::string name;              // as in the archive, control bytes shown as \xHH: "resources/lpv_tables.txt"
  std::uint32_t crc32 = 0;       // the recorded CRC-32 of the uncompressed bytes (zlib's algorithm)
  std::uint64_t size_bytes = 0;  // the recorded uncompressed size
};

// The file entries under resources/ (folders left out), in archive order, read from the zip's directory
// only: nothing is inflated, so a look at what an FMU carries costs a few reads, not an extraction. Throws
// ImportError naming the archive when it cannot be opened as a zip or an entry's record cannot be read.
std::vector<ArchiveEntry> list_resource_entries(const std::filesystem::path& archive);

}  // namespace dieselmpc::master
