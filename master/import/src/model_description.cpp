#include "dieselmpc/import/model_description.hpp"

#include "dieselmpc/md/xml_io.hpp"

namespace dieselmpc::master {

ModelDescription parse_model_description(const std::filesystem::path& file) {
  try {
    return md::parse_model_description_file(file);
  } catch (const md::ParseError& e) {
    throw ImportError(e.what());
  }
}

ModelDescription parse_model_description_text(const std::string& xml, const std::string& source) {
  try {
    return md::parse_model_description_string(xml, source);
  } catch (const md::ParseError& e) {
    throw ImportError(e.what());
  }
}

}  // namespace dieselmpc::master
