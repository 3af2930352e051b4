// The study tables' shared pieces (tables.cpp defines them; targets.cpp uses them too): the runs by
// (scenario, tuning), number and % change formatting, Markdown tables.
#pragma once

#include <map>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/paper/tables.hpp"

namespace dieselmpc::study::detail {

// The runs by (scenario, tuning); throws StudyError when one appears twice.
std::map<std::pair<Scenario, Tuning>, const RunResult*> index_runs(std::span<const RunResult> runs);
std::string fmt_value(double v);            // about four significant digits
std::string arrow(double change_pct);       // up / down arrow or "="
std::string fmt_change(double change_pct);  // "↓ 12.345%"
std::string md_row(const std::vector<std::string>& cells);
std::string md_table(const std::vector<std::string>& header, const std::vector<std::vector<std::string>>& rows);

}  // namespace dieselmpc::study::detail
