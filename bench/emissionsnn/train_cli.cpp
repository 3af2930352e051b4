// `dieselmpc train` without the master's CLI, for whole-command timings (run_bench.sh) and for
// trying the procedure before the CLI links it: bench_emissionsnn_train_cli --help.
#include "train/train_main.hpp"

int main(int argc, char** argv) {
  // train_main expects argv[0] to be the subcommand name.
  char name[] = "train";
  argv[0] = name;
  return dieselmpc::train::train_main(argc, argv);
}
