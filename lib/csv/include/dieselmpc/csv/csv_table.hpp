// A numeric CSV table: a header row of column names, an optional unit row (or a sidecar file),
// then numeric rows. Used for exogenous inputs, recorded results, test-cell data and NN training
// sets, so that every pipeline step reads and writes the same layout.
//
// Layout accepted by read_csv():
//   # comment lines (anywhere, first character '#') are skipped; generated files use them to name
//   #   the command that made them.
//   time,p_im,chi_egr          <- names (RFC 4180 quoting allowed: "a,b")
//   s,kPa,%                    <- optional unit row: detected when any field is not a number;
//                                 "[kPa]" brackets are stripped
//   0,101.3,0
//   0.1,101.5,1.2
// Sidecar: if there is no unit row and "<file>.units" exists, each of its lines is "name,unit".
// Numbers: decimal or exponent notation, "nan", "inf", "-inf". An empty field is an error (a real
// gap must be written as nan). Every error names file:line:column.
#pragma once

#include <chrono>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace dieselmpc::csv {

class CsvError : public std::runtime_error {
public:
  CsvError(std::string file, std::size_t line, std::size_t column, const std::string& what);
  const std::string& file() const { return file_; }
  std::size_t line() const { return line_; }      // 1-based; 0 = not tied to a line
  std::size_t column() const { return column_; }  // 1-based field number; 0 = whole line

private:
  std::string file_;
  std::size_t line_;
  std::size_t column_;
};

enum class UnitRow { Auto, Present, Absent };

struct ReadOptions {
  char delimiter = ',';
  UnitRow unit_row = UnitRow::Auto;
  bool use_sidecar = true;  // look for "<file>.units" when the file has no unit row
};

struct Table {
  std::string source;                     // file name (or label) the table came from
  std::vector<std::string> names;         // one per column, unique
  std::vector<std::string> units;         // one per column; "" when unknown
  std::vector<std::vector<double>> data;  // data[column][row]

  std::size_t rows() const { return data.empty() ? 0 : data.front().size(); }
  std::size_t cols() const { return names.size(); }
  std::optional<std::size_t> find(std::string_view name) const;
  // Index of a column; throws CsvError naming the file and the missing column.
  std::size_t index(std::string_view name) const;
  const std::vector<double>& column(std::string_view name) const { return data[index(name)]; }
  const std::string& unit(std::string_view name) const { return units[index(name)]; }
  // Appends a column; throws if the name exists or the length differs from rows().
  void add_column(std::string name, std::string unit, std::vector<double> values);
};

Table read_csv(const std::filesystem::path& file, const ReadOptions& options = {});
// Same as read_csv on text held in memory; `source` names it in errors.
Table parse_csv(std::string_view text, const std::string& source, const ReadOptions& options = {});

// Splits one CSV record into fields (RFC 4180 quotes, surrounding blanks trimmed). When given,
// *unterminated_quote tells whether the line ended inside a quoted field.
std::vector<std::string> split_record(std::string_view line, char delimiter = ',', bool* unterminated_quote = nullptr);
// Parses a number as read_csv does; nullopt when the text is not a number.
std::optional<double> parse_number(std::string_view text);
// Shortest text that reads back to exactly the same double.
std::string format_number(double value);
// The text Writer writes for a value (digits as Writer::set_significant_digits) into [first, last), which
// must hold kMaxValueChars; returns the end of the text.
constexpr std::size_t kMaxValueChars = 40;
char* format_value(char* first, char* last, double value, int digits);

// Streams rows to a file, flushed as it goes so that a run that fails keeps everything before:
// by default every row reaches the file at once; set_flush_interval(s) batches rows and flushes
// at least every s seconds (and on flush() / destruction), which is ~30x cheaper per row.
class Writer {
public:
  // comments: lines written first, each prefixed with "# ". units may be empty (no unit row).
  Writer(const std::filesystem::path& file, std::vector<std::string> names,
         std::vector<std::string> units = {}, const std::vector<std::string>& comments = {});
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;
  void write_row(std::span<const double> values);
  // One row already formatted (format_value, comma-separated, no line end): for a caller that also keeps
  // the values as the text reads back (master::SeriesRecorder), so each value is formatted once.
  void write_formatted_row(std::string_view fields);
  void flush();
  // 0 (default): shortest text that reads back exactly; n: n significant digits (results for
  // people and spreadsheets, e.g. 15 so that 0.1 * 3 prints as 0.3).
  void set_significant_digits(int digits) { digits_ = digits; }
  void set_flush_interval(double seconds) { flush_interval_s_ = seconds; }
  std::size_t rows_written() const { return rows_; }
  const std::filesystem::path& path() const { return path_; }

private:
  std::filesystem::path path_;
  std::ofstream out_;
  std::size_t cols_;
  std::size_t rows_ = 0;
  int digits_ = 0;
  double flush_interval_s_ = 0.0;
  std::chrono::steady_clock::time_point last_flush_ = std::chrono::steady_clock::now();
  std::string buffer_;
  void end_row();
};

void write_csv(const std::filesystem::path& file, const Table& table,
               const std::vector<std::string>& comments = {});

}  // namespace dieselmpc::csv
