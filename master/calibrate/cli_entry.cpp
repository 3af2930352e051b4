// The symbol the CLI's subcommand table (master/cli/subcommands.cpp) refers to.
#include "calibrate/calibrate_main.hpp"

namespace dieselmpc::cli {
int calibrate_main(int argc, char** argv) { return calibrate::calibrate_main(argc, argv); }
}  // namespace dieselmpc::cli
