// libFuzzer target: the ELF reader `check` runs on an FMU's binary before anything of it is loaded.
// Seeds: the project's FMU libraries and the fixture libraries.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "dieselmpc/check/elf_reader.hpp"
#include "dieselmpc/import/archive.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)dieselmpc::check::exported_symbols_of(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.so");
  } catch (const dieselmpc::master::ImportError&) {
  }
  return 0;
}
