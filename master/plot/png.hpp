// PNG encoder and reader for 8-bit RGB images (ISO/IEC 15948). Chunks and the CRC-32 are written
// here; the zlib stream is Debian's zlib (deflate). The reader exists to check what the encoder wrote
// (signature, every chunk's CRC, IHDR, the zlib stream's Adler-32, the row filters) and reads any
// non-interlaced 8-bit RGB PNG.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <stdexcept>
#include <string>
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
  Rgb at(int x, int y) const;
  void set(int x, int y, Rgb c);
};

// CRC-32 of PNG / zlib (polynomial 0xEDB88320, reflected, initial and final xor 0xFFFFFFFF);
// `crc` continues a running value.
std::uint32_t crc32(std::span<const std::uint8_t> bytes, std::uint32_t crc = 0);
// Adler-32 of the zlib format (RFC 1950).
std::uint32_t adler32(std::span<const std::uint8_t> bytes, std::uint32_t adler = 1);

std::vector<std::uint8_t> encode_png(const Image& image);
void write_png(const std::filesystem::path& file, const Image& image);

// Reads an encoded PNG back; throws PlotError naming `source` and what is wrong.
Image decode_png(std::span<const std::uint8_t> bytes, const std::string& source = "png");
Image read_png(const std::filesystem::path& file);

}  // namespace dieselmpc::plot
