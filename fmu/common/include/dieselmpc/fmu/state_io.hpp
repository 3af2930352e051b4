// Pointer-free writer/reader for a unit's hidden state (integrator history, counters, ...).
// Every item carries a one-byte type tag, so a unit that reads back in a different order
// or type than it wrote gets a StateFormatError naming the item instead of garbage.
#pragma once

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace dieselmpc::fmu {

class StateFormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class StateWriter {
 public:
  void write_f64(double v);
  void write_i64(std::int64_t v);
  void write_u64(std::uint64_t v);
  void write_bool(bool v);
  void write_string(std::string_view s);
  void write_f64_array(std::span<const double> v);
  void write_bytes(std::span<const std::uint8_t> v);

  const std::vector<std::uint8_t>& bytes() const { return buf_; }
  std::vector<std::uint8_t>& bytes() { return buf_; }

 private:
  void raw(const void* p, std::size_t n);
  void tag(std::uint8_t t) { buf_.push_back(t); }
  std::vector<std::uint8_t> buf_;
};

class StateReader {
 public:
  StateReader(const std::uint8_t* data, std::size_t size, std::string what = "FMU state")
      : p_(data), n_(size), what_(std::move(what)) {}
  explicit StateReader(std::span<const std::uint8_t> s, std::string what = "FMU state")
      : StateReader(s.data(), s.size(), std::move(what)) {}

  double read_f64();
  std::int64_t read_i64();
  std::uint64_t read_u64();
  bool read_bool();
  std::string read_string();
  std::vector<double> read_f64_array();
  // Reads exactly expected.size() doubles into it (throws if the stored length differs).
  void read_f64_array_into(std::span<double> expected);
  std::vector<std::uint8_t> read_bytes();

  std::size_t remaining() const { return n_ - pos_; }
  std::size_t position() const { return pos_; }
  bool at_end() const { return pos_ == n_; }

 private:
  void raw(void* out, std::size_t n);
  void expect_tag(std::uint8_t t, const char* type);
  std::uint64_t read_length(const char* type);
  const std::uint8_t* p_;
  std::size_t n_;
  std::size_t pos_ = 0;
  std::string what_;
};

}  // namespace dieselmpc::fmu
