#include "dieselmpc/system/fmu_dir.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::master {

void resolve_fmu_sources(SystemSpec& spec, const fs::path& fmu_dir) {
  std::error_code ec;
  if (!fs::is_directory(fmu_dir, ec))
    throw SystemError("--fmu-dir " + fmu_dir.string() + ": not a folder");
  for (auto& c : spec.components) {
    std::string text = c.source_text;
    if (text.rfind("file:", 0) == 0) text = text.substr(5);  // the SSP file: form of a relative path
    const fs::path written(text);
    if (written.empty() || written.is_absolute()) continue;
    const fs::path candidate = fmu_dir / written;
    if (fs::is_regular_file(candidate, ec)) c.source = candidate;
  }
}

}  // namespace dieselmpc::master
