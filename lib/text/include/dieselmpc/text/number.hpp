// The one way a double becomes text in this project. Each function names the format it writes, so a
// file format or message keeps its exact bytes; pick the one the file or message documents.
#pragma once

#include <string>

namespace dieselmpc::text {

// The shortest text that reads back to exactly `value` (std::to_chars): "0.1", "1e+20", "inf", "nan".
// The format of every number the project writes into a data file (CSV, LPV tables).
std::string shortest(double value);

// printf's "%.<significant_digits>g": "%g" (6 digits) for messages, "%.17g" where a number must read
// back exactly in a fixed-width style (GUID text, state messages).
std::string general(double value, int significant_digits = 6);

// The fewest significant digits p for which "%.<p>g" reads back to exactly `value` ("1e+02" for 100):
// exact like shortest(), in printf's %g spelling.
std::string shortest_general(double value);

// printf's "%.<decimals>f".
std::string fixed(double value, int decimals);

}  // namespace dieselmpc::text
