#include "dieselmpc/import/archive.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zip.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <unordered_set>
#include <vector>

namespace fs = std::filesystem;

namespace dieselmpc::master {

namespace {
// The folders of the TempDirs alive in this process. Never destroyed, so an exit handler that runs after
// the static destructors can still read it.
struct LiveTempDirs {
  std::mutex mutex;
  std::unordered_set<std::string> paths;
};
LiveTempDirs& live_temp_dirs() {
  static auto* dirs = new LiveTempDirs();
  return *dirs;
}
}  // namespace

TempDir::TempDir(const std::string& prefix, fs::path parent) {
  if (parent.empty()) {
    const char* t = std::getenv("TMPDIR");
    parent = (t && *t) ? fs::path(t) : fs::path("/tmp");
  }
  std::string templ = (parent / (prefix + "XXXXXX")).string();
  std::vector<char> buf(templ.begin(), templ.end());
  buf.push_back('\0');
  if (!::mkdtemp(buf.data()))
    throw ImportError("cannot create a cache folder under " + parent.string() + ": " + std::strerror(errno));
  path_ = buf.data();
  std::lock_guard<std::mutex> lock(live_temp_dirs().mutex);
  live_temp_dirs().paths.insert(path_.string());
}

TempDir::~TempDir() {
  if (keep_ || path_.empty()) return;
  {
    std::lock_guard<std::mutex> lock(live_temp_dirs().mutex);
    live_temp_dirs().paths.erase(path_.string());
  }
  std::error_code ec;
  fs::remove_all(path_, ec);
}

void TempDir::keep() {
  keep_ = true;
  std::lock_guard<std::mutex> lock(live_temp_dirs().mutex);
  live_temp_dirs().paths.erase(path_.string());
}

void remove_live_temp_dirs() noexcept {
  std::lock_guard<std::mutex> lock(live_temp_dirs().mutex);
  for (const auto& p : live_temp_dirs().paths) {
    std::error_code ec;
    fs::remove_all(p, ec);
  }
  live_temp_dirs().paths.clear();
}

std::string unsafe_entry_reason(const std::string& name) {
  if (name.empty()) return "empty entry name";
  // C0 controls, DEL, and the C1 controls U+0080..U+009F (UTF-8 C2 80..C2 9F, as libzip decodes
  // CP437/UTF-8 names): they hide or rewrite what a terminal shows of the name.
  for (std::size_t i = 0; i < name.size(); ++i) {
    const auto c = static_cast<unsigned char>(name[i]);
    const bool c1 = c == 0xC2 && i + 1 < name.size() && static_cast<unsigned char>(name[i + 1]) >= 0x80 &&
                    static_cast<unsigned char>(name[i + 1]) <= 0x9F;
    if (c < 0x20 || c == 0x7F || c1) return "control character in the entry name";
  }
  if (name.find('\\') != std::string::npos) return "backslash in the entry name (zip paths use '/')";
  if (name.front() == '/') return "absolute path";
  if (name.size() >= 2 && name[1] == ':') return "drive-letter path";
  std::size_t start = 0;
  while (start <= name.size()) {
    std::size_t end = name.find('/', start);
    if (end == std::string::npos) end = name.size();
    std::string part = name.substr(start, end - start);
    if (part == "..") return "'..' path component (zip slip)";
    if (part == ".") return "'.' path component";
    if (part.empty() && end != name.size()) return "empty path component";
    start = end + 1;
  }
  return "";
}

namespace {

// The name as a message may show it: control bytes as \xHH, at most 200 characters.
std::string printable(const std::string& name) {
  std::string out;
  for (unsigned char c : name) {
    if (out.size() >= 200) return out + "...";
    if (c < 0x20 || c == 0x7F) {
      char buf[5];
      std::snprintf(buf, sizeof buf, "\\x%02X", c);
      out += buf;
    } else {
      out += static_cast<char>(c);
    }
  }
  return out;
}

struct ZipCloser {
  void operator()(zip_t* z) const { zip_discard(z); }
};
struct ZipFileCloser {
  void operator()(zip_file_t* f) const { zip_fclose(f); }
};

using Zip = std::unique_ptr<zip_t, ZipCloser>;

// The one way an archive is opened (read-only): ImportError naming it when it is not a readable zip.
Zip open_archive(const fs::path& archive) {
  int err = 0;
  Zip za(zip_open(archive.c_str(), ZIP_RDONLY, &err));
  if (!za) {
    zip_error_t ze;
    zip_error_init_with_code(&ze, err);
    std::string msg = zip_error_strerror(&ze);
    zip_error_fini(&ze);
    throw ImportError(archive.string() + ": not a readable FMU archive (zip): " + msg);
  }
  return za;
}

}  // namespace

std::vector<ArchiveEntry> list_resource_entries(const fs::path& archive) {
  const Zip za = open_archive(archive);
  const zip_int64_t n = zip_get_num_entries(za.get(), 0);
  if (n < 0) throw ImportError(archive.string() + ": cannot list the archive entries");
  std::vector<ArchiveEntry> out;
  for (zip_int64_t i = 0; i < n; ++i) {
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat_index(za.get(), static_cast<zip_uint64_t>(i), 0, &st) != 0 || !(st.valid & ZIP_STAT_NAME))
      throw ImportError(archive.string() + ": cannot read entry #" + std::to_string(i));
    const std::string name = st.name;
    if (name.rfind("resources/", 0) != 0 || name.back() == '/') continue;
    if (!(st.valid & ZIP_STAT_CRC) || !(st.valid & ZIP_STAT_SIZE))
      throw ImportError(archive.string() + ": entry '" + printable(name) + "': no CRC-32 or size recorded");
    out.push_back({printable(name), st.crc, st.size});
  }
  return out;
}

void extract_archive(const fs::path& archive, const fs::path& destination, const ExtractLimits& limits) {
  const std::string where = archive.string();
  const Zip za = open_archive(archive);
  zip_int64_t n = zip_get_num_entries(za.get(), 0);
  if (n < 0) throw ImportError(where + ": cannot list the archive entries");
  if (static_cast<std::uint64_t>(n) > limits.max_entries)
    throw ImportError(where + ": " + std::to_string(n) + " entries, more than the limit of " +
                      std::to_string(limits.max_entries));
  std::unordered_set<std::string> seen;
  std::uint64_t total = 0;
  std::vector<char> buf(1 << 16);
  for (zip_int64_t i = 0; i < n; ++i) {
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat_index(za.get(), static_cast<zip_uint64_t>(i), 0, &st) != 0 || !(st.valid & ZIP_STAT_NAME))
      throw ImportError(where + ": cannot read entry #" + std::to_string(i));
    std::string name = st.name;
    const std::string ent = where + ": entry '" + printable(name) + "': ";
    if (auto why = unsafe_entry_reason(name); !why.empty()) throw ImportError(ent + "rejected, " + why);
    // libzip decodes a name without the UTF-8 flag as CP437, turning control bytes into graphics
    // (0x1B into U+2190): the bytes as stored are checked too.
    if (const char* raw = zip_get_name(za.get(), static_cast<zip_uint64_t>(i), ZIP_FL_ENC_RAW))
      for (const char* p = raw; *p; ++p)
        if (static_cast<unsigned char>(*p) < 0x20 || *p == 0x7F)
          throw ImportError(ent + "rejected, control character in the entry name");
    std::string key = name.back() == '/' ? name.substr(0, name.size() - 1) : name;
    if (!seen.insert(key).second) throw ImportError(ent + "rejected, duplicate name in the archive");
    zip_uint8_t opsys = 0;
    zip_uint32_t attr = 0;
    if (zip_file_get_external_attributes(za.get(), static_cast<zip_uint64_t>(i), 0, &opsys, &attr) == 0 &&
        opsys == ZIP_OPSYS_UNIX) {
      mode_t mode = static_cast<mode_t>(attr >> 16);
      if (S_ISLNK(mode)) throw ImportError(ent + "rejected, symbolic link");
      if ((mode & S_IFMT) != 0 && !S_ISREG(mode) && !S_ISDIR(mode))
        throw ImportError(ent + "rejected, not a regular file or folder");
    }
    if ((st.valid & ZIP_STAT_ENCRYPTION_METHOD) && st.encryption_method != ZIP_EM_NONE)
      throw ImportError(ent + "rejected, encrypted");
    if ((st.valid & ZIP_STAT_SIZE) && st.size > limits.max_entry_bytes)
      throw ImportError(ent + "rejected, " + std::to_string(st.size) + " bytes uncompressed, more than the limit of " +
                        std::to_string(limits.max_entry_bytes) + " bytes");
    fs::path out = destination / fs::path(name);
    if (name.back() == '/') {
      fs::create_directories(out);
      continue;
    }
    fs::create_directories(out.parent_path());
    std::unique_ptr<zip_file_t, ZipFileCloser> zf(zip_fopen_index(za.get(), static_cast<zip_uint64_t>(i), 0));
    if (!zf) throw ImportError(ent + "cannot open: " + zip_strerror(za.get()));
    // O_EXCL|O_NOFOLLOW: never write through something that already exists at that path.
    int fd = ::open(out.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd < 0) throw ImportError(ent + "cannot create " + out.string() + ": " + std::strerror(errno));
    std::uint64_t written = 0;
    for (;;) {
      zip_int64_t got = zip_fread(zf.get(), buf.data(), buf.size());
      if (got < 0) {
        ::close(fd);
        throw ImportError(ent + "corrupt data: " + zip_file_strerror(zf.get()));
      }
      if (got == 0) break;
      written += static_cast<std::uint64_t>(got);
      total += static_cast<std::uint64_t>(got);
      if (written > limits.max_entry_bytes) {
        ::close(fd);
        throw ImportError(ent + "rejected, inflates beyond the limit of " + std::to_string(limits.max_entry_bytes) +
                          " bytes");
      }
      if (total > limits.max_total_bytes) {
        ::close(fd);
        throw ImportError(ent + "rejected, archive inflates beyond the total limit of " +
                          std::to_string(limits.max_total_bytes) + " bytes");
      }
      const char* p = buf.data();
      zip_int64_t left = got;
      while (left > 0) {
        ssize_t w = ::write(fd, p, static_cast<std::size_t>(left));
        if (w < 0) {
          if (errno == EINTR) continue;
          int e = errno;
          ::close(fd);
          throw ImportError(ent + "write to " + out.string() + " failed: " + std::strerror(e));
        }
        p += w;
        left -= w;
      }
    }
    if (::close(fd) != 0) throw ImportError(ent + "write to " + out.string() + " failed: " + std::strerror(errno));
  }
}

}  // namespace dieselmpc::master
