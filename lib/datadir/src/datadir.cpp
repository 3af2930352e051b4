#include "dieselmpc/datadir/datadir.hpp"

#include <cstdlib>
#include <stdexcept>
#include <system_error>

namespace dieselmpc::datadir {
namespace fs = std::filesystem;

namespace {

// Resolves links where the path exists (a build tree's share/dieselmpc/resources is a link).
fs::path resolved(const fs::path& p) {
  std::error_code ec;
  const fs::path c = fs::canonical(p, ec);
  return ec ? p : c;
}

}  // namespace

Found find() {
  if (const char* env = std::getenv("DIESELMPC_DATA_DIR"); env && *env) {
    std::error_code ec;
    if (!fs::is_directory(env, ec))
      throw std::runtime_error(std::string("DIESELMPC_DATA_DIR=") + env + " is not a folder");
    return {resolved(env), "from $DIESELMPC_DATA_DIR"};
  }
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec)
    for (fs::path dir = exe.parent_path(); !dir.empty(); dir = dir.parent_path()) {
      const fs::path share = dir / "share" / "dieselmpc";
      if (fs::is_directory(share, ec)) return {share, "beside the executable " + exe.string()};
      if (dir == dir.root_path()) break;
    }
  return {fs::path("."), "the current folder (no share/dieselmpc/ above the executable, no $DIESELMPC_DATA_DIR)"};
}

fs::path data_dir() { return find().dir; }
fs::path resources_dir() { return resolved(data_dir() / "resources"); }
fs::path cycles_dir() { return resolved(data_dir() / "cycles"); }
fs::path fmu_dir() { return resolved(data_dir() / "fmus"); }

}  // namespace dieselmpc::datadir
