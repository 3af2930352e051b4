// The exported files of the virtual test cell, in the layout of a test-cell export (docs/dyno.md):
// '#' header lines (what, command, version, seed, system, design, procedure, every sensor), a names row,
// a units row, numeric rows. Column names are DESIGN.md's variable names, so `dieselmpc train` reads the
// files without a column map.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/dyno/procedures.hpp"

namespace dieselmpc::dyno {

// Exported columns in file order: Table 1 candidates, NOx, soot, then the extra channels and soot mass.
struct ExportColumn {
  std::string name, unit;
  std::size_t reading;  // index into Reading::measured / clean
  std::size_t raw;      // index into the raw sources (chain_sources order)
};
std::vector<ExportColumn> export_columns(const SensorSettings& s);
// The paper's Table 1 candidates, in the table's order, as DESIGN.md names them.
const std::vector<std::string>& table1_candidates();

struct FileHeader {
  std::vector<std::string> lines;  // without the "# "
};

void write_steady_state(const std::filesystem::path& file, const SteadyOutcome& out, const SensorSettings& s,
                        const FileHeader& header, bool truth);
void write_failures(const std::filesystem::path& file, const SteadyOutcome& out, const FileHeader& header);

// Streams transient samples (flushed as it goes).
class TransientWriter {
public:
  TransientWriter(const std::filesystem::path& file, const SensorSettings& s, const FileHeader& header, bool truth);
  void write(const TransientSample& x);
  std::size_t rows() const { return rows_; }

private:
  std::vector<ExportColumn> cols_;
  bool truth_;
  std::unique_ptr<csv::Writer> w_;
  std::vector<double> row_;
  std::size_t rows_ = 0;
};

}  // namespace dieselmpc::dyno
