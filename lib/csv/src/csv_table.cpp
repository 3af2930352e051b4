#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/text/number.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <unordered_set>

namespace dieselmpc::csv {

namespace {

std::string position(const std::string& file, std::size_t line, std::size_t column) {
  // Appended piecewise: `s += ":" + std::to_string(n)` trips a false -Wrestrict in GCC 12.
  std::string s = file;
  if (line > 0) s.append(1, ':').append(std::to_string(line));
  if (column > 0) s.append(1, ':').append(std::to_string(column));
  return s;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::string strip_brackets(std::string s) {
  if (s == "-") return "";
  if (s.size() >= 2 && ((s.front() == '[' && s.back() == ']') || (s.front() == '(' && s.back() == ')')))
    return s.substr(1, s.size() - 2);
  return s;
}

bool is_blank(std::string_view line) { return trim(line).empty(); }

// Input text quoted in a message: at most 80 characters, so that a 100 MB field does not become a
// 100 MB message.
std::string quote_excerpt(std::string_view s) {
  constexpr std::size_t kShown = 80;
  // Appended piecewise (a false -Wrestrict in GCC 12 otherwise, as in position()).
  std::string out(1, '\'');
  out.append(s.substr(0, kShown));
  if (s.size() <= kShown) return out.append(1, '\'');
  return out.append("...' (").append(std::to_string(s.size())).append(" characters)");
}

// No CSV the pipeline reads comes near this; a bound on memory for a device or a wrong file.
constexpr std::uint64_t kMaxCsvBytes = std::uint64_t{4} << 30;

}  // namespace

CsvError::CsvError(std::string file, std::size_t line, std::size_t column, const std::string& what)
    : std::runtime_error(position(file, line, column) + ": " + what),
      file_(std::move(file)), line_(line), column_(column) {}

std::optional<std::size_t> Table::find(std::string_view name) const {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return i;
  return std::nullopt;
}

std::size_t Table::index(std::string_view name) const {
  if (auto i = find(name)) return *i;
  std::string known;
  for (std::size_t i = 0; i < names.size() && i < 20; ++i) known += (known.empty() ? "" : ", ") + quote_excerpt(names[i]);
  if (names.size() > 20) known += ", ... (" + std::to_string(names.size()) + " in all)";
  throw CsvError(source, 0, 0, "no column named " + quote_excerpt(name) + " (columns: " + known + ")");
}

void Table::add_column(std::string name, std::string unit, std::vector<double> values) {
  if (find(name)) throw CsvError(source, 0, 0, "duplicate column '" + name + "'");
  if (!names.empty() && values.size() != rows())
    throw CsvError(source, 0, 0, "column '" + name + "' has " + std::to_string(values.size()) +
                                     " rows, the table has " + std::to_string(rows()));
  names.push_back(std::move(name));
  units.push_back(std::move(unit));
  data.push_back(std::move(values));
}

std::vector<std::string> split_record(std::string_view line, char delimiter, bool* unterminated_quote) {
  std::vector<std::string> fields;
  std::string field;
  bool quoted = false, was_quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    char c = line[i];
    if (quoted) {
      if (c == '"') {
        if (i + 1 < line.size() && line[i + 1] == '"') { field += '"'; ++i; }
        else quoted = false;
      } else {
        field += c;
      }
    } else if (c == '"' && trim(field).empty()) {
      field.clear();
      quoted = was_quoted = true;
    } else if (c == delimiter) {
      fields.push_back(was_quoted ? field : std::string(trim(field)));
      field.clear();
      was_quoted = false;
    } else if (!(was_quoted && (c == ' ' || c == '\t' || c == '\r'))) {
      field += c;
    }
  }
  fields.push_back(was_quoted ? field : std::string(trim(field)));
  if (unterminated_quote) *unterminated_quote = quoted;
  return fields;
}

std::optional<double> parse_number(std::string_view text) {
  text = trim(text);
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  if (text.empty()) return std::nullopt;
  double v = 0.0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ptr != text.data() + text.size()) return std::nullopt;
  if (ec == std::errc::result_out_of_range) {
    // Denormal underflow reads as 0 with the right sign; overflow is reported as not a number.
    std::string s(text);
    double r = std::strtod(s.c_str(), nullptr);
    if (std::isinf(r)) return std::nullopt;
    return r;
  }
  if (ec != std::errc()) return std::nullopt;
  return v;
}

std::string format_number(double value) { return text::shortest(value); }

char* format_value(char* first, char* last, double value, int digits) {
  return digits > 0 ? std::to_chars(first, last, value, std::chars_format::general, digits).ptr
                    : std::to_chars(first, last, value).ptr;
}

Table parse_csv(std::string_view text, const std::string& source, const ReadOptions& options) {
  Table t;
  t.source = source;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  enum { Header, MaybeUnits, Rows } stage = Header;
  auto next_line = [&](std::string_view& out) {
    if (pos >= text.size()) return false;
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    out = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    return true;
  };
  if (text.substr(0, 3) == "\xEF\xBB\xBF") pos = 3;  // UTF-8 byte-order mark from spreadsheets
  std::string_view line;
  while (next_line(line)) {
    if (is_blank(line) || trim(line).front() == '#') continue;
    bool unterminated = false;
    auto fields = split_record(line, options.delimiter, &unterminated);
    if (unterminated)
      throw CsvError(source, line_no, fields.size(),
                     "unterminated quote (a quoted field must end with '\"' on the same line)");
    if (stage == Header) {
      std::unordered_set<std::string> seen;
      for (std::size_t c = 0; c < fields.size(); ++c) {
        if (fields[c].empty()) throw CsvError(source, line_no, c + 1, "empty column name in the header row");
        if (!seen.insert(fields[c]).second)
          throw CsvError(source, line_no, c + 1, "duplicate column name " + quote_excerpt(fields[c]));
      }
      t.names = fields;
      t.units.assign(fields.size(), "");
      t.data.assign(fields.size(), {});
      stage = MaybeUnits;
      continue;
    }
    if (fields.size() != t.names.size())
      throw CsvError(source, line_no, 0,
                     "row has " + std::to_string(fields.size()) + " fields, the header has " +
                         std::to_string(t.names.size()));
    if (stage == MaybeUnits) {
      stage = Rows;
      bool units = options.unit_row == UnitRow::Present;
      if (options.unit_row == UnitRow::Auto) {
        // A unit row has at least one non-number and no number other than "1" (dimensionless),
        // so that a typo in the first data row is reported instead of being taken for units.
        bool any_text = false, any_number = false;
        for (const auto& f : fields) {
          if (f.empty() || f == "-" || f == "1") continue;
          (parse_number(f) ? any_number : any_text) = true;
        }
        units = any_text && !any_number;
      }
      if (units) {
        for (std::size_t c = 0; c < fields.size(); ++c) t.units[c] = strip_brackets(fields[c]);
        continue;
      }
    }
    for (std::size_t c = 0; c < fields.size(); ++c) {
      if (fields[c].empty())
        throw CsvError(source, line_no, c + 1, "empty value in column " + quote_excerpt(t.names[c]) + " (write nan for a gap)");
      auto v = parse_number(fields[c]);
      if (!v)
        throw CsvError(source, line_no, c + 1,
                       quote_excerpt(fields[c]) + " in column " + quote_excerpt(t.names[c]) + " is not a number");
      t.data[c].push_back(*v);
    }
  }
  if (stage == Header) throw CsvError(source, line_no, 0, "no header row (the file is empty)");
  return t;
}

Table read_csv(const std::filesystem::path& file, const ReadOptions& options) {
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) throw CsvError(file.string(), 0, 0, "is a directory, not a CSV file");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw CsvError(file.string(), 0, 0, "cannot open the file for reading");
  std::string text;
  char chunk[1 << 16];
  while (in) {
    in.read(chunk, sizeof chunk);
    text.append(chunk, static_cast<std::size_t>(in.gcount()));
    if (text.size() > kMaxCsvBytes)
      throw CsvError(file.string(), 0, 0, "more than " + std::to_string(kMaxCsvBytes >> 30) +
                                              " GiB: not read (a device such as /dev/zero, or the wrong file?)");
  }
  if (in.bad()) throw CsvError(file.string(), 0, 0, "read error");
  Table t = parse_csv(text, file.string(), options);
  bool any_unit = false;
  for (const auto& u : t.units) any_unit = any_unit || !u.empty();
  std::filesystem::path sidecar = file.string() + ".units";
  if (!any_unit && options.use_sidecar && std::filesystem::exists(sidecar)) {
    std::ifstream sc(sidecar);
    std::string line;
    std::size_t n = 0;
    while (std::getline(sc, line)) {
      ++n;
      if (is_blank(line) || trim(line).front() == '#') continue;
      auto f = split_record(line, options.delimiter);
      if (f.size() != 2) throw CsvError(sidecar.string(), n, 0, "expected 'name,unit'");
      auto i = t.find(f[0]);
      if (!i) throw CsvError(sidecar.string(), n, 1, "unit given for unknown column " + quote_excerpt(f[0]));
      t.units[*i] = strip_brackets(f[1]);
    }
  }
  return t;
}

namespace {
std::string quote_if_needed(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos && (s.empty() || (s.front() != ' ' && s.back() != ' ')))
    return s;
  std::string q = "\"";
  for (char c : s) { if (c == '"') q += '"'; q += c; }
  return q + "\"";
}
}  // namespace

Writer::Writer(const std::filesystem::path& file, std::vector<std::string> names,
               std::vector<std::string> units, const std::vector<std::string>& comments)
    : path_(file), out_(file, std::ios::binary | std::ios::trunc), cols_(names.size()) {
  if (!out_) throw CsvError(file.string(), 0, 0, "cannot open the file for writing");
  if (!units.empty() && units.size() != names.size())
    throw CsvError(file.string(), 0, 0, "writer given " + std::to_string(units.size()) + " units for " +
                                            std::to_string(names.size()) + " columns");
  for (const auto& c : comments) out_ << "# " << c << "\n";
  for (std::size_t i = 0; i < names.size(); ++i) out_ << (i ? "," : "") << quote_if_needed(names[i]);
  out_ << "\n";
  if (!units.empty()) {
    for (std::size_t i = 0; i < units.size(); ++i)
      out_ << (i ? "," : "") << quote_if_needed(units[i].empty() ? "-" : units[i]);
    out_ << "\n";
  }
  out_.flush();
  if (!out_) throw CsvError(file.string(), 0, 0, "write failed");
}

Writer::~Writer() {
  try {
    flush();
  } catch (...) {  // a destructor must not throw; write errors surface from write_row/flush
  }
}

void Writer::write_row(std::span<const double> values) {
  if (values.size() != cols_)
    throw CsvError(path_.string(), 0, 0, "row of " + std::to_string(values.size()) + " values for " +
                                             std::to_string(cols_) + " columns");
  char buf[kMaxValueChars];
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i) buffer_ += ',';
    buffer_.append(buf, format_value(buf, buf + sizeof buf, values[i], digits_));
  }
  end_row();
}

void Writer::write_formatted_row(std::string_view fields) {
  buffer_.append(fields);
  end_row();
}

void Writer::end_row() {
  buffer_ += '\n';
  ++rows_;
  if (flush_interval_s_ <= 0.0 || buffer_.size() > (1u << 20)) {
    flush();
  } else {
    auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_flush_).count() >= flush_interval_s_) flush();
  }
}

void Writer::flush() {
  last_flush_ = std::chrono::steady_clock::now();
  if (buffer_.empty()) return;
  out_.write(buffer_.data(), static_cast<std::streamsize>(buffer_.size()));
  out_.flush();
  buffer_.clear();
  if (!out_) throw CsvError(path_.string(), rows_, 0, "write failed (disk full?)");
}

void write_csv(const std::filesystem::path& file, const Table& table, const std::vector<std::string>& comments) {
  bool any_unit = false;
  for (const auto& u : table.units) any_unit = any_unit || !u.empty();
  Writer w(file, table.names, any_unit ? table.units : std::vector<std::string>{}, comments);
  std::vector<double> row(table.cols());
  for (std::size_t r = 0; r < table.rows(); ++r) {
    for (std::size_t c = 0; c < table.cols(); ++c) row[c] = table.data[c][r];
    w.write_row(row);
  }
}

}  // namespace dieselmpc::csv
