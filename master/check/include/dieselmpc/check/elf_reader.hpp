// The exported symbols of an ELF64 x86-64 shared library, read without loading it (`dieselmpc check`
// lists what an FMU's binary exports before anything of it runs). The file is untrusted: every
// offset, size and count is checked against the file size with overflow-safe arithmetic.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace dieselmpc::check {

// Defined, exported (GLOBAL/WEAK) function and object symbols of an ELF shared library.
// Throws master::ImportError "<file>: not a readable ELF64 library (<why>)".
std::vector<std::string> exported_symbols(const std::filesystem::path& so);
// The same from the file's bytes; `name` is what the messages call the file.
std::vector<std::string> exported_symbols_of(std::string_view elf_bytes, const std::string& name);

}  // namespace dieselmpc::check
