// What the figures are made of and read back as: colours, an 8-bit RGB raster, the library's error
// type. PNG files are written and read by cairo (figure.hpp); the reader exists so that tests and
// callers can check what was written.
#pragma once

#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <vector>

namespace dieselmpc::plot {

class PlotError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // row-major, 3 bytes per pixel
  Image() = default;
  Image(int w, int h, Rgb fill = {255, 255, 255});
  Rgb at(int x, int y) const;  // throws PlotError outside the image
};

// Reads a PNG file (any colour type cairo reads: composited over white when it has alpha); throws
// PlotError naming the file and what is wrong.
Image read_png(const std::filesystem::path& file);

}  // namespace dieselmpc::plot
