// The symbol the CLI's subcommand table (master/cli/subcommands.cpp) refers to.
#include "train/train_main.hpp"

namespace dieselmpc::cli {
int train_main(int argc, char** argv);
int train_main(int argc, char** argv) { return train::train_main(argc, argv); }
}  // namespace dieselmpc::cli
