// libFuzzer target: modelDescription.xml reader and FMI 2.0 rule checker (what `check` and the
// importer run on an FMU from elsewhere). Seeds: the shipped FMUs' and fixtures' model descriptions.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>

#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/md/xml_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string xml(reinterpret_cast<const char*>(data), size);
  try {
    auto md = dieselmpc::md::parse_model_description_string(xml, "fuzz.xml");
    for (const auto& f : dieselmpc::md::check_semantics(md)) (void)dieselmpc::md::format_finding("fuzz.xml", f);
  } catch (const std::exception&) {  // a refused document is the expected outcome
  }
  return 0;
}
