#include "fmu_builder.hpp"
#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/test_support/shell.hpp"

#include <unistd.h>
#include <zip.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace dmpc_test {

fs::path fixture_dir() { return DMPC_TEST_FIXTURE_FMU_DIR; }
fs::path fixture(const std::string& n) {
  fs::path p = fixture_dir() / n;
  if (!fs::exists(p)) throw std::runtime_error("fixture not built: " + p.string());
  return p;
}
fs::path nocancel_library() { return DMPC_TEST_FIXTURE_FMU_DIR "/gain_nocancel/Gain.so"; }
fs::path crash_library() { return DMPC_TEST_FIXTURE_FMU_DIR "/gain_crash/Gain.so"; }
fs::path hang_library() { return DMPC_TEST_FIXTURE_FMU_DIR "/gain_hang/Gain.so"; }
fs::path broken_gain_library(const std::string& variant) {
  fs::path p = fs::path(DMPC_TEST_FIXTURE_FMU_DIR) / ("gain_" + variant) / "Gain.so";
  if (!fs::exists(p)) throw std::runtime_error(p.string() + ": no such fixture variant");
  return p;
}
fs::path broken_gain_fmu(const std::string& variant, const fs::path& dst) {
  auto entries = read_zip(fixture("Gain.fmu"));
  bool replaced = false;
  for (auto& e : entries)
    if (e.name == "binaries/linux64/Gain.so") { e.data = read_file(broken_gain_library(variant)); replaced = true; }
  if (!replaced) throw std::runtime_error("Gain.fmu has no binaries/linux64/Gain.so");
  write_zip(dst, entries);
  return dst;
}
fs::path shared_dir() { return DMPC_TEST_SHARED_DIR; }

std::vector<Entry> read_zip(const fs::path& zip) {
  int err = 0;
  zip_t* z = zip_open(zip.c_str(), ZIP_RDONLY, &err);
  if (!z) throw std::runtime_error("cannot open " + zip.string());
  std::vector<Entry> out;
  for (zip_int64_t i = 0; i < zip_get_num_entries(z, 0); ++i) {
    zip_stat_t st;
    zip_stat_index(z, i, 0, &st);
    Entry e;
    e.name = st.name;
    if (e.name.back() == '/') continue;  // folders are implied by the file names
    zip_file_t* f = zip_fopen_index(z, i, 0);
    e.data.resize(st.size);
    zip_fread(f, e.data.data(), st.size);
    zip_fclose(f);
    zip_uint8_t os;
    zip_uint32_t attr;
    if (zip_file_get_external_attributes(z, i, 0, &os, &attr) == 0 && os == ZIP_OPSYS_UNIX && (attr >> 16))
      e.mode = attr >> 16;
    out.push_back(std::move(e));
  }
  zip_discard(z);
  return out;
}

void write_zip(const fs::path& zip, const std::vector<Entry>& entries) {
  int err = 0;
  zip_t* z = zip_open(zip.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  if (!z) throw std::runtime_error("cannot create " + zip.string());
  for (const auto& e : entries) {
    zip_source_t* src = zip_source_buffer(z, e.data.data(), e.data.size(), 0);
    zip_int64_t idx = zip_file_add(z, e.name.c_str(), src, ZIP_FL_ENC_UTF_8);
    if (idx < 0) {
      zip_source_free(src);
      std::string msg = zip_strerror(z);
      zip_discard(z);
      throw std::runtime_error("libzip refused entry '" + e.name + "': " + msg);
    }
    zip_file_set_external_attributes(z, idx, 0, ZIP_OPSYS_UNIX, static_cast<zip_uint32_t>(e.mode) << 16);
  }
  if (zip_close(z) != 0) throw std::runtime_error("cannot write " + zip.string());
}

namespace {
std::uint32_t crc32(const std::string& s) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : s) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return ~c;
}
void put16(std::string& o, unsigned v) { o += char(v & 0xFF); o += char((v >> 8) & 0xFF); }
void put32(std::string& o, std::uint32_t v) { put16(o, v & 0xFFFF); put16(o, v >> 16); }
}  // namespace

void write_raw_zip(const fs::path& zip, const std::vector<Entry>& entries) {
  // PKWARE APPNOTE 4.3.7 (local header), 4.3.12 (central directory), 4.3.16 (end record).
  std::string out, central;
  for (const auto& e : entries) {
    std::uint32_t offset = static_cast<std::uint32_t>(out.size()), crc = crc32(e.data);
    std::uint32_t size = static_cast<std::uint32_t>(e.data.size());
    put32(out, 0x04034b50); put16(out, 10); put16(out, 0); put16(out, 0); put16(out, 0); put16(out, 0);
    put32(out, crc); put32(out, size); put32(out, size);
    put16(out, static_cast<unsigned>(e.name.size())); put16(out, 0);
    out += e.name;
    out += e.data;
    put32(central, 0x02014b50); put16(central, (3 << 8) | 20); put16(central, 10); put16(central, 0);
    put16(central, 0); put16(central, 0); put16(central, 0);
    put32(central, crc); put32(central, size); put32(central, size);
    put16(central, static_cast<unsigned>(e.name.size())); put16(central, 0); put16(central, 0);
    put16(central, 0); put16(central, 0); put32(central, static_cast<std::uint32_t>(e.mode) << 16);
    put32(central, offset);
    central += e.name;
  }
  std::uint32_t cd_offset = static_cast<std::uint32_t>(out.size());
  out += central;
  put32(out, 0x06054b50); put16(out, 0); put16(out, 0);
  put16(out, static_cast<unsigned>(entries.size())); put16(out, static_cast<unsigned>(entries.size()));
  put32(out, static_cast<std::uint32_t>(central.size())); put32(out, cd_offset); put16(out, 0);
  write_file(zip, out);
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void write_file(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error("cannot write " + p.string());
}
std::string replace(std::string s, const std::string& from, const std::string& to) {
  auto pos = s.find(from);
  if (pos == std::string::npos) throw std::runtime_error("test setup: '" + from + "' not found");
  return s.replace(pos, from.size(), to);
}

int run(const std::string& command, std::string& output) {
  return dieselmpc::test_support::run_shell(command, output);
}

}  // namespace dmpc_test
