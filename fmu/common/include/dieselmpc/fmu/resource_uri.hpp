// fmi2Instantiate's fmuResourceLocation -> local directory.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string_view>

namespace dieselmpc::fmu {

class ResourceUriError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Accepts file:///abs, file:/abs, file://localhost/abs, file://abs-less forms FMI Library
// sends ("file://" + "/abs"), percent-encoding anywhere in the path, with or without a
// trailing slash, and a plain absolute path. Throws ResourceUriError for other schemes,
// remote hosts, relative paths and malformed percent escapes. No trailing slash in the result.
std::filesystem::path resource_dir_from_uri(std::string_view uri);

}  // namespace dieselmpc::fmu
