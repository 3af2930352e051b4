#include "dieselmpc/fmu/resource_uri.hpp"

#include <string>

namespace dieselmpc::fmu {

namespace {

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string percent_decode(std::string_view s, std::string_view whole) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '%') {
      out.push_back(s[i]);
      continue;
    }
    if (i + 2 >= s.size() || hex_value(s[i + 1]) < 0 || hex_value(s[i + 2]) < 0)
      throw ResourceUriError("fmuResourceLocation '" + std::string(whole) +
                             "': malformed percent escape at position " + std::to_string(i));
    const char decoded = static_cast<char>(hex_value(s[i + 1]) * 16 + hex_value(s[i + 2]));
    if (decoded == '\0')
      throw ResourceUriError("fmuResourceLocation '" + std::string(whole) + "': %00 in path");
    out.push_back(decoded);
    i += 2;
  }
  return out;
}

bool starts_with_ci(std::string_view s, std::string_view prefix) {
  if (s.size() < prefix.size()) return false;
  for (std::size_t i = 0; i < prefix.size(); ++i) {
    char a = s[i];
    if (a >= 'A' && a <= 'Z') a = static_cast<char>(a - 'A' + 'a');
    if (a != prefix[i]) return false;
  }
  return true;
}

}  // namespace

std::filesystem::path resource_dir_from_uri(std::string_view uri) {
  const std::string whole(uri);
  std::string_view path;
  if (starts_with_ci(uri, "file:")) {
    std::string_view rest = uri.substr(5);
    if (rest.substr(0, 2) == "//") {
      rest.remove_prefix(2);
      if (starts_with_ci(rest, "%2f")) {
        path = rest;  // host-less with the whole absolute path percent-encoded
      } else {
        // Authority: empty (file:///abs) or localhost; anything else is a remote host.
        const auto slash = rest.find('/');
        const std::string_view host = rest.substr(0, slash);
        if (!host.empty() && !(host.size() == 9 && starts_with_ci(host, "localhost")))
          throw ResourceUriError("fmuResourceLocation '" + whole + "': remote host '" +
                                 std::string(host) + "' is not supported (local files only)");
        if (slash == std::string_view::npos)
          throw ResourceUriError("fmuResourceLocation '" + whole + "': no path");
        path = rest.substr(slash);
      }
    } else {
      path = rest;  // file:/abs
    }
  } else if (!uri.empty() && uri.front() == '/') {
    path = uri;  // a plain absolute path: some importers send it
  } else {
    throw ResourceUriError("fmuResourceLocation '" + whole +
                           "': expected a file: URI (file:///abs/path) or an absolute path");
  }
  // Query and fragment are not part of a file path.
  const auto qf = path.find_first_of("?#");
  if (qf != std::string_view::npos) path = path.substr(0, qf);
  std::string decoded = percent_decode(path, whole);
  if (decoded.empty() || decoded.front() != '/')
    throw ResourceUriError("fmuResourceLocation '" + whole + "': the path is not absolute");
  while (decoded.size() > 1 && decoded.back() == '/') decoded.pop_back();
  return std::filesystem::path(decoded);
}

}  // namespace dieselmpc::fmu
