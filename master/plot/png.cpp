#include "plot/png.hpp"

#include <zlib.h>

#include <array>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>

namespace dieselmpc::plot {

Image::Image(int w, int h, Rgb fill) : width(w), height(h) {
  if (w <= 0 || h <= 0) throw PlotError("image: size " + std::to_string(w) + "x" + std::to_string(h) + " is not positive");
  rgb.resize(static_cast<std::size_t>(w) * h * 3);
  for (std::size_t i = 0; i < rgb.size(); i += 3) rgb[i] = fill.r, rgb[i + 1] = fill.g, rgb[i + 2] = fill.b;
}

Rgb Image::at(int x, int y) const {
  const std::size_t i = (static_cast<std::size_t>(y) * width + x) * 3;
  return {rgb[i], rgb[i + 1], rgb[i + 2]};
}

void Image::set(int x, int y, Rgb c) {
  if (x < 0 || y < 0 || x >= width || y >= height) return;
  const std::size_t i = (static_cast<std::size_t>(y) * width + x) * 3;
  rgb[i] = c.r, rgb[i + 1] = c.g, rgb[i + 2] = c.b;
}

namespace {

const std::array<std::uint32_t, 256>& crc_table() {
  static const auto table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t n = 0; n < 256; ++n) {
      std::uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  return table;
}

void put_be32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<std::uint8_t>(v >> s));
}

std::uint32_t get_be32(const std::uint8_t* p) {
  return (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) | p[3];
}

void put_chunk(std::vector<std::uint8_t>& out, const char type[4], std::span<const std::uint8_t> data) {
  put_be32(out, static_cast<std::uint32_t>(data.size()));
  const std::size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  put_be32(out, crc32(std::span(out).subspan(start)));
}

constexpr std::array<std::uint8_t, 8> kSignature{0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};

int paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
}

}  // namespace

std::uint32_t crc32(std::span<const std::uint8_t> bytes, std::uint32_t crc) {
  const auto& t = crc_table();
  std::uint32_t c = crc ^ 0xFFFFFFFFu;
  for (std::uint8_t b : bytes) c = t[(c ^ b) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::uint32_t adler32(std::span<const std::uint8_t> bytes, std::uint32_t adler) {
  constexpr std::uint32_t kMod = 65521;
  std::uint32_t a = adler & 0xFFFF, b = adler >> 16;
  std::size_t i = 0;
  while (i < bytes.size()) {
    // 5552 is the longest run for which b cannot overflow 32 bits before the modulo (RFC 1950).
    const std::size_t n = std::min<std::size_t>(5552, bytes.size() - i);
    for (std::size_t k = 0; k < n; ++k) a += bytes[i + k], b += a;
    a %= kMod, b %= kMod;
    i += n;
  }
  return (b << 16) | a;
}

std::vector<std::uint8_t> encode_png(const Image& image) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != static_cast<std::size_t>(image.width) * image.height * 3)
    throw PlotError("encode_png: image size and pixel buffer disagree");
  // Filter "Sub" on every row: plots are mostly flat colour, which Sub turns into runs of zeros.
  const std::size_t stride = static_cast<std::size_t>(image.width) * 3;
  std::vector<std::uint8_t> raw;
  raw.reserve((stride + 1) * image.height);
  for (int y = 0; y < image.height; ++y) {
    const std::uint8_t* row = image.rgb.data() + y * stride;
    raw.push_back(1);
    for (std::size_t i = 0; i < stride; ++i) raw.push_back(static_cast<std::uint8_t>(row[i] - (i >= 3 ? row[i - 3] : 0)));
  }
  uLongf zlen = compressBound(raw.size());
  std::vector<std::uint8_t> z(zlen);
  if (compress2(z.data(), &zlen, raw.data(), raw.size(), 6) != Z_OK) throw PlotError("encode_png: zlib deflate failed");
  z.resize(zlen);

  std::vector<std::uint8_t> out(kSignature.begin(), kSignature.end());
  std::vector<std::uint8_t> ihdr;
  put_be32(ihdr, static_cast<std::uint32_t>(image.width));
  put_be32(ihdr, static_cast<std::uint32_t>(image.height));
  ihdr.insert(ihdr.end(), {8, 2, 0, 0, 0});  // 8-bit, truecolour, deflate, adaptive filtering, no interlace
  put_chunk(out, "IHDR", ihdr);
  put_chunk(out, "IDAT", z);
  put_chunk(out, "IEND", {});
  return out;
}

void write_png(const std::filesystem::path& file, const Image& image) {
  const auto bytes = encode_png(image);
  std::ofstream f(file, std::ios::binary);
  if (!f) throw PlotError("write_png: cannot open " + file.string() + " for writing");
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw PlotError("write_png: writing " + file.string() + " failed");
}

Image decode_png(std::span<const std::uint8_t> bytes, const std::string& source) {
  auto fail = [&](const std::string& what) { return PlotError(source + ": " + what); };
  if (bytes.size() < 8 || !std::equal(kSignature.begin(), kSignature.end(), bytes.begin()))
    throw fail("not a PNG (signature)");
  std::size_t pos = 8;
  int w = 0, h = 0;
  bool seen_ihdr = false, seen_iend = false;
  std::vector<std::uint8_t> z;
  while (pos < bytes.size()) {
    if (bytes.size() - pos < 12) throw fail("truncated chunk at byte " + std::to_string(pos));
    const std::uint32_t len = get_be32(&bytes[pos]);
    if (len > bytes.size() - pos - 12) throw fail("chunk length past the end at byte " + std::to_string(pos));
    const std::string type(reinterpret_cast<const char*>(&bytes[pos + 4]), 4);
    const auto body = bytes.subspan(pos + 4, 4 + len);
    if (crc32(body) != get_be32(&bytes[pos + 8 + len])) throw fail("CRC mismatch in chunk " + type);
    const std::uint8_t* d = &bytes[pos + 8];
    if (!seen_ihdr && type != "IHDR") throw fail("first chunk is " + type + ", not IHDR");
    if (type == "IHDR") {
      if (len != 13) throw fail("IHDR length " + std::to_string(len));
      w = static_cast<int>(get_be32(d));
      h = static_cast<int>(get_be32(d + 4));
      if (w <= 0 || h <= 0) throw fail("IHDR size");
      if (d[8] != 8 || d[9] != 2 || d[10] != 0 || d[11] != 0 || d[12] != 0)
        throw fail("only 8-bit RGB, deflate, non-interlaced PNG is read");
      seen_ihdr = true;
    } else if (type == "IDAT") {
      z.insert(z.end(), d, d + len);
    } else if (type == "IEND") {
      seen_iend = true;
      pos += 12 + len;
      break;
    }
    pos += 12 + len;
  }
  if (!seen_iend) throw fail("no IEND chunk");
  if (z.size() < 6) throw fail("zlib stream too short");
  if ((z[0] & 0x0F) != 8 || ((z[0] << 8) | z[1]) % 31 != 0) throw fail("bad zlib header");
  const std::size_t stride = static_cast<std::size_t>(w) * 3;
  std::vector<std::uint8_t> raw((stride + 1) * h);
  uLongf rlen = raw.size();
  // zlib's own Adler check is part of inflate; the explicit check below confirms the trailer with ours.
  if (uncompress(raw.data(), &rlen, z.data(), z.size()) != Z_OK || rlen != raw.size())
    throw fail("zlib stream does not inflate to " + std::to_string(raw.size()) + " bytes");
  if (adler32(raw) != get_be32(&z[z.size() - 4])) throw fail("Adler-32 mismatch");
  Image img(w, h);
  for (int y = 0; y < h; ++y) {
    const std::uint8_t f = raw[y * (stride + 1)];
    const std::uint8_t* in = &raw[y * (stride + 1) + 1];
    std::uint8_t* out = img.rgb.data() + y * stride;
    const std::uint8_t* up = y > 0 ? out - stride : nullptr;
    for (std::size_t i = 0; i < stride; ++i) {
      const int a = i >= 3 ? out[i - 3] : 0, b = up ? up[i] : 0, c = (up && i >= 3) ? up[i - 3] : 0;
      int v;
      switch (f) {
        case 0: v = in[i]; break;
        case 1: v = in[i] + a; break;
        case 2: v = in[i] + b; break;
        case 3: v = in[i] + (a + b) / 2; break;
        case 4: v = in[i] + paeth(a, b, c); break;
        default: throw fail("row " + std::to_string(y) + " has filter type " + std::to_string(f));
      }
      out[i] = static_cast<std::uint8_t>(v);
    }
  }
  return img;
}

Image read_png(const std::filesystem::path& file) {
  std::ifstream f(file, std::ios::binary);
  if (!f) throw PlotError("read_png: cannot open " + file.string());
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return decode_png(bytes, file.string());
}

}  // namespace dieselmpc::plot
