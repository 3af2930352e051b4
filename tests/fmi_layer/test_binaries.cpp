// Every project FMU: the ELF dynamic section of its .so (read here, not with readelf), its
// exported symbols, and its archive layout.
#include <elf.h>
#include <zip.h>

#include <cstring>
#include <fstream>
#include <regex>
#include <set>

#include "fmi2/fmi2Functions.h"
#include "test_support.hpp"

namespace fmi_layer_test {
namespace {

struct ElfInfo {
  std::vector<std::string> needed;
  std::vector<std::string> exported;  // defined, global/weak, default visibility
  std::string error;
};

ElfInfo read_elf(const std::string& path) {
  ElfInfo info;
  std::ifstream f(path, std::ios::binary);
  std::vector<char> d((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  auto in_range = [&](std::uint64_t off, std::uint64_t n) { return off <= d.size() && n <= d.size() - off; };
  if (d.size() < sizeof(Elf64_Ehdr) || std::memcmp(d.data(), ELFMAG, SELFMAG) != 0) {
    info.error = "not an ELF file";
    return info;
  }
  Elf64_Ehdr eh;
  std::memcpy(&eh, d.data(), sizeof eh);
  if (eh.e_ident[EI_CLASS] != ELFCLASS64 || eh.e_ident[EI_DATA] != ELFDATA2LSB || eh.e_machine != EM_X86_64) {
    info.error = "not a little-endian x86-64 ELF64 file";
    return info;
  }
  if (eh.e_shentsize != sizeof(Elf64_Shdr) || !in_range(eh.e_shoff, std::uint64_t(eh.e_shnum) * sizeof(Elf64_Shdr))) {
    info.error = "bad section header table";
    return info;
  }
  std::vector<Elf64_Shdr> sh(eh.e_shnum);
  std::memcpy(sh.data(), d.data() + eh.e_shoff, sh.size() * sizeof(Elf64_Shdr));
  auto str = [&](const Elf64_Shdr& strtab, std::uint64_t off) -> std::string {
    if (off >= strtab.sh_size || !in_range(strtab.sh_offset, strtab.sh_size)) return "<bad>";
    const char* p = d.data() + strtab.sh_offset + off;
    return std::string(p, strnlen(p, strtab.sh_size - off));
  };
  for (const auto& s : sh) {
    if (s.sh_link >= sh.size() || !in_range(s.sh_offset, s.sh_size)) continue;
    const auto& strtab = sh[s.sh_link];
    if (s.sh_type == SHT_DYNAMIC) {
      for (std::uint64_t o = 0; o + sizeof(Elf64_Dyn) <= s.sh_size; o += sizeof(Elf64_Dyn)) {
        Elf64_Dyn dyn;
        std::memcpy(&dyn, d.data() + s.sh_offset + o, sizeof dyn);
        if (dyn.d_tag == DT_NULL) break;
        if (dyn.d_tag == DT_NEEDED) info.needed.push_back(str(strtab, dyn.d_un.d_val));
      }
    } else if (s.sh_type == SHT_DYNSYM) {
      for (std::uint64_t o = sizeof(Elf64_Sym); o + sizeof(Elf64_Sym) <= s.sh_size; o += sizeof(Elf64_Sym)) {
        Elf64_Sym sym;
        std::memcpy(&sym, d.data() + s.sh_offset + o, sizeof sym);
        const int bind = ELF64_ST_BIND(sym.st_info), type = ELF64_ST_TYPE(sym.st_info);
        if (sym.st_shndx == SHN_UNDEF || type == STT_SECTION || type == STT_FILE) continue;
        if ((bind == STB_GLOBAL || bind == STB_WEAK || bind == STB_GNU_UNIQUE) &&
            ELF64_ST_VISIBILITY(sym.st_other) == STV_DEFAULT)
          info.exported.push_back(str(strtab, sym.st_name));
      }
    }
  }
  return info;
}

std::string so_of(const ProjectFmu& f) {
  return std::string(f.unpacked_dir) + "/binaries/linux64/" + f.model_identifier + ".so";
}

TEST(FmuBinaries, ProjectListIncludesTheFixture) {
  bool found = false;
  for (const auto& f : kProjectFmus) found |= std::string(f.name) == "FixtureLag";
  EXPECT_TRUE(found) << "dieselmpc_add_fmu() must record every FMU in DIESELMPC_FMUS";
}

TEST(FmuBinaries, NeedNothingBeyondTheCRuntime) {
  const std::regex allowed(R"((libc|libm|libdl|libpthread)\.so\.[0-9]+|ld-linux-x86-64\.so\.2)");
  for (const auto& f : kProjectFmus) {
    const auto info = read_elf(so_of(f));
    ASSERT_TRUE(info.error.empty()) << so_of(f) << ": " << info.error;
    EXPECT_FALSE(info.needed.empty()) << f.name << ": no DT_NEEDED at all is suspicious";
    for (const auto& n : info.needed)
      EXPECT_TRUE(std::regex_match(n, allowed)) << f.name << " needs " << n
                                                << " (link it statically or ship it inside the FMU)";
  }
}

TEST(FmuBinaries, ExportOnlyTheFmi2Api) {
  const std::set<std::string> cs_functions = {DIESELMPC_FMI2_CS_FUNCTION_NAMES};
  for (const auto& f : kProjectFmus) {
    const auto info = read_elf(so_of(f));
    ASSERT_TRUE(info.error.empty()) << info.error;
    std::set<std::string> exported(info.exported.begin(), info.exported.end());
    for (const auto& name : exported)
      EXPECT_EQ(name.rfind("fmi2", 0), 0u) << f.name << " exports " << name;
    for (const auto& name : cs_functions)
      EXPECT_TRUE(exported.count(name)) << f.name << " does not export " << name;
  }
}

TEST(FmuBinaries, ElfReaderSeesALibraryThatNeedsMore) {
  // The checks above must be able to fail: this test binary links libstdc++ dynamically.
  const auto info = read_elf("/proc/self/exe");
  ASSERT_TRUE(info.error.empty()) << info.error;
  bool has_stdcxx = false;
  for (const auto& n : info.needed) has_stdcxx |= n.find("libstdc++") != std::string::npos;
  EXPECT_TRUE(has_stdcxx);
}

TEST(FmuArchives, StandardLayout) {
  for (const auto& f : kProjectFmus) {
    int err = 0;
    zip_t* z = zip_open(f.archive, ZIP_RDONLY, &err);
    ASSERT_NE(z, nullptr) << f.archive << ": cannot open (libzip error " << err << ")";
    std::set<std::string> names;
    const zip_int64_t n = zip_get_num_entries(z, 0);
    for (zip_int64_t i = 0; i < n; ++i) {
      zip_stat_t st;
      ASSERT_EQ(zip_stat_index(z, static_cast<zip_uint64_t>(i), 0, &st), 0);
      const std::string name = st.name;
      names.insert(name);
      EXPECT_EQ(name.find('\\'), std::string::npos) << f.name << ": backslash in " << name;
      EXPECT_NE(name.front(), '/') << f.name << ": absolute entry " << name;
      EXPECT_NE(name.rfind("./", 0), 0u) << f.name << ": entry " << name << " starts with ./";
      EXPECT_TRUE(st.comp_method == ZIP_CM_STORE || st.comp_method == ZIP_CM_DEFLATE)
          << f.name << ": " << name << " uses compression method " << st.comp_method;
    }
    zip_close(z);
    EXPECT_TRUE(names.count("modelDescription.xml")) << f.name << ": no modelDescription.xml at the root";
    const std::string so = std::string("binaries/linux64/") + f.model_identifier + ".so";
    EXPECT_TRUE(names.count(so)) << f.name << ": no " << so;
    for (const auto& name : names) {
      const bool ok = name == "modelDescription.xml" || name.rfind("binaries/", 0) == 0 ||
                      name.rfind("resources/", 0) == 0 || name.rfind("documentation/", 0) == 0 ||
                      name.rfind("sources/", 0) == 0;
      EXPECT_TRUE(ok) << f.name << ": unexpected entry " << name;
    }
  }
}

TEST(FmuArchives, FixtureShipsItsResource) {
  int err = 0;
  zip_t* z = zip_open(kFixtureArchive, ZIP_RDONLY, &err);
  ASSERT_NE(z, nullptr);
  EXPECT_GE(zip_name_locate(z, "resources/fixture_lag.txt", 0), 0);
  zip_close(z);
}

}  // namespace
}  // namespace fmi_layer_test
