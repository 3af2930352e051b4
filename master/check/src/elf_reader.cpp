#include "dieselmpc/check/elf_reader.hpp"

#include <elf.h>

#include <cstdint>
#include <cstring>
#include <fstream>

#include "dieselmpc/import/archive.hpp"

namespace dieselmpc::check {

namespace {

// Larger than any FMU binary the archive limits let through; a bound on what is read into memory.
constexpr std::uint64_t kMaxElfBytes = std::uint64_t{1} << 31;

// [offset, offset + count * size) lies inside a file of `file_size` bytes (no wrap-around).
bool range_inside(std::uint64_t offset, std::uint64_t count, std::uint64_t size, std::uint64_t file_size) {
  if (offset > file_size) return false;
  if (size != 0 && count > (file_size - offset) / size) return false;
  return true;
}

}  // namespace

std::vector<std::string> exported_symbols_of(std::string_view data, const std::string& name) {
  auto bad = [&](const std::string& why) {
    return master::ImportError(name + ": not a readable ELF64 library (" + why + ")");
  };
  const std::uint64_t file_size = data.size();
  if (file_size < sizeof(Elf64_Ehdr) || std::memcmp(data.data(), ELFMAG, SELFMAG) != 0) throw bad("no ELF header");
  Elf64_Ehdr eh;
  std::memcpy(&eh, data.data(), sizeof eh);
  if (eh.e_ident[EI_CLASS] != ELFCLASS64) throw bad("not 64-bit");
  if (eh.e_ident[EI_DATA] != ELFDATA2LSB) throw bad("not little-endian");
  if (eh.e_machine != EM_X86_64) throw bad("not x86-64");
  if (eh.e_shentsize != sizeof(Elf64_Shdr) || !range_inside(eh.e_shoff, eh.e_shnum, sizeof(Elf64_Shdr), file_size))
    throw bad("section table out of range");
  auto section = [&](std::size_t i) {
    Elf64_Shdr sh;
    std::memcpy(&sh, data.data() + eh.e_shoff + i * sizeof(Elf64_Shdr), sizeof sh);
    return sh;
  };
  std::vector<std::string> out;
  for (std::size_t i = 0; i < eh.e_shnum; ++i) {
    const Elf64_Shdr sh = section(i);
    if (sh.sh_type != SHT_DYNSYM) continue;
    if (sh.sh_link >= eh.e_shnum || sh.sh_entsize != sizeof(Elf64_Sym) || !range_inside(sh.sh_offset, 1, sh.sh_size, file_size))
      throw bad("dynamic symbol table out of range");
    const Elf64_Shdr str = section(sh.sh_link);
    if (str.sh_type != SHT_STRTAB || !range_inside(str.sh_offset, 1, str.sh_size, file_size))
      throw bad("string table out of range");
    const char* names = data.data() + str.sh_offset;
    for (std::uint64_t k = 0; k < sh.sh_size / sizeof(Elf64_Sym); ++k) {
      Elf64_Sym s;
      std::memcpy(&s, data.data() + sh.sh_offset + k * sizeof(Elf64_Sym), sizeof s);
      const int bind = ELF64_ST_BIND(s.st_info), type = ELF64_ST_TYPE(s.st_info);
      if (s.st_shndx == SHN_UNDEF || (bind != STB_GLOBAL && bind != STB_WEAK)) continue;
      if (type != STT_FUNC && type != STT_OBJECT && type != STT_GNU_IFUNC) continue;
      if (ELF64_ST_VISIBILITY(s.st_other) != STV_DEFAULT && ELF64_ST_VISIBILITY(s.st_other) != STV_PROTECTED) continue;
      if (s.st_name >= str.sh_size) throw bad("symbol name out of range");
      const char* symbol = names + s.st_name;
      out.emplace_back(symbol, strnlen(symbol, str.sh_size - s.st_name));
    }
  }
  return out;
}

std::vector<std::string> exported_symbols(const std::filesystem::path& so) {
  std::ifstream in(so, std::ios::binary | std::ios::ate);
  if (!in) throw master::ImportError(so.string() + ": cannot open");
  const auto size = static_cast<std::uint64_t>(in.tellg());
  if (size > kMaxElfBytes)
    throw master::ImportError(so.string() + ": " + std::to_string(size) + " bytes, larger than any FMU binary accepted (" +
                              std::to_string(kMaxElfBytes) + ")");
  std::string data(size, '\0');
  in.seekg(0);
  if (!in.read(data.data(), static_cast<std::streamsize>(size))) throw master::ImportError(so.string() + ": cannot read");
  return exported_symbols_of(data, so.string());
}

}  // namespace dieselmpc::check
