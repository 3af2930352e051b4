#pragma once
// The LPV table file: a line-oriented text format written by the identification step and read by the
// controller. The format is specified in docs/hierarchicalmpc.md ("LPV table file"); in short:
//
//   dieselmpc-lpv 2                       (version 1 files, without emissions_state, are read as linear states)
//   command <the command line that produced the file>
//   emissions_state NOx <linear | log OFFSET> soot <linear | log OFFSET>
//   sample_time_emissions_s <Ts>
//   sample_time_airpath_s <Ts>
//   grid N_e_rpm <n> <v1> ... <vn>
//   grid w_inj_mg <m> <v1> ... <vm>
//   point <i> <j> N_e_rpm <v> w_inj_mg <v>
//     emissions.A a11 a12 a21 a22        (row-major)  ... one line per entry, see the doc
//   end
//
// '#' starts a comment (to the end of the line); blank lines are ignored. Errors name file:line.
#include <iosfwd>
#include <string>

#include "dieselmpc/lpv/lpv_table.hpp"

namespace dieselmpc::hierarchicalmpc {

void write_lpv_table(std::ostream& out, const LpvTable& table);
void write_lpv_table_file(const std::string& path, const LpvTable& table);

// `name` is used in error messages (file name). Throws LpvError("name:line: ...").
LpvTable read_lpv_table(std::istream& in, const std::string& name);
LpvTable read_lpv_table_file(const std::string& path);

}  // namespace dieselmpc::hierarchicalmpc
