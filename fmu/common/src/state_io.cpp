#include "dieselmpc/fmu/state_io.hpp"

#include <bit>
#include <cstring>

namespace dieselmpc::fmu {

static_assert(std::endian::native == std::endian::little,
              "the FMU state format is little-endian; add byte swapping for this platform");

namespace {
enum Tag : std::uint8_t { kF64 = 1, kI64, kU64, kBool, kString, kF64Array, kBytes };
const char* tag_name(std::uint8_t t) {
  switch (t) {
    case kF64: return "f64";
    case kI64: return "i64";
    case kU64: return "u64";
    case kBool: return "bool";
    case kString: return "string";
    case kF64Array: return "f64 array";
    case kBytes: return "bytes";
    default: return "unknown";
  }
}
}  // namespace

void StateWriter::raw(const void* p, std::size_t n) {
  const auto* b = static_cast<const std::uint8_t*>(p);
  buf_.insert(buf_.end(), b, b + n);
}
void StateWriter::write_f64(double v) { tag(kF64); raw(&v, sizeof v); }
void StateWriter::write_i64(std::int64_t v) { tag(kI64); raw(&v, sizeof v); }
void StateWriter::write_u64(std::uint64_t v) { tag(kU64); raw(&v, sizeof v); }
void StateWriter::write_bool(bool v) { tag(kBool); buf_.push_back(v ? 1 : 0); }
void StateWriter::write_string(std::string_view s) {
  tag(kString);
  const std::uint64_t n = s.size();
  raw(&n, sizeof n);
  raw(s.data(), s.size());
}
void StateWriter::write_f64_array(std::span<const double> v) {
  tag(kF64Array);
  const std::uint64_t n = v.size();
  raw(&n, sizeof n);
  raw(v.data(), v.size_bytes());
}
void StateWriter::write_bytes(std::span<const std::uint8_t> v) {
  tag(kBytes);
  const std::uint64_t n = v.size();
  raw(&n, sizeof n);
  raw(v.data(), v.size());
}

void StateReader::raw(void* out, std::size_t n) {
  if (n > remaining())
    throw StateFormatError(what_ + ": truncated at byte " + std::to_string(pos_) + " (need " +
                           std::to_string(n) + " more bytes, " + std::to_string(remaining()) +
                           " left)");
  if (n == 0) return;  // an empty item: `out` may be an empty vector's null data()
  std::memcpy(out, p_ + pos_, n);
  pos_ += n;
}

void StateReader::expect_tag(std::uint8_t t, const char* type) {
  std::uint8_t got = 0;
  raw(&got, 1);
  if (got != t)
    throw StateFormatError(what_ + ": at byte " + std::to_string(pos_ - 1) + " expected a " +
                           type + " item but found a " + tag_name(got) +
                           " item (save_state and load_state disagree)");
}

std::uint64_t StateReader::read_length(const char* type) {
  std::uint64_t n = 0;
  raw(&n, sizeof n);
  if (n > remaining())
    throw StateFormatError(what_ + ": " + type + " length " + std::to_string(n) +
                           " exceeds the remaining " + std::to_string(remaining()) + " bytes");
  return n;
}

double StateReader::read_f64() { expect_tag(kF64, "f64"); double v; raw(&v, sizeof v); return v; }
std::int64_t StateReader::read_i64() {
  expect_tag(kI64, "i64");
  std::int64_t v;
  raw(&v, sizeof v);
  return v;
}
std::uint64_t StateReader::read_u64() {
  expect_tag(kU64, "u64");
  std::uint64_t v;
  raw(&v, sizeof v);
  return v;
}
bool StateReader::read_bool() {
  expect_tag(kBool, "bool");
  std::uint8_t v;
  raw(&v, 1);
  if (v > 1) throw StateFormatError(what_ + ": bool item is neither 0 nor 1");
  return v == 1;
}
std::string StateReader::read_string() {
  expect_tag(kString, "string");
  const auto n = read_length("string");
  std::string s(n, '\0');
  raw(s.data(), n);
  return s;
}
std::vector<double> StateReader::read_f64_array() {
  expect_tag(kF64Array, "f64 array");
  std::uint64_t n = 0;
  raw(&n, sizeof n);
  if (n > remaining() / sizeof(double))
    throw StateFormatError(what_ + ": f64 array length " + std::to_string(n) +
                           " exceeds the remaining bytes");
  std::vector<double> v(n);
  raw(v.data(), n * sizeof(double));
  return v;
}
void StateReader::read_f64_array_into(std::span<double> expected) {
  const auto v = read_f64_array();
  if (v.size() != expected.size())
    throw StateFormatError(what_ + ": f64 array has " + std::to_string(v.size()) +
                           " elements, expected " + std::to_string(expected.size()));
  std::memcpy(expected.data(), v.data(), v.size() * sizeof(double));
}
std::vector<std::uint8_t> StateReader::read_bytes() {
  expect_tag(kBytes, "bytes");
  const auto n = read_length("bytes");
  std::vector<std::uint8_t> v(n);
  raw(v.data(), n);
  return v;
}

}  // namespace dieselmpc::fmu
