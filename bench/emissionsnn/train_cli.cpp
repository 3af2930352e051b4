// `dieselmpc train` as its own program, for whole-command timings (run_bench.sh): the command line's
// train command alone (bench_emissionsnn_train_cli --help).
#include <vector>

#include "dieselmpc/cli/cli.hpp"

int main(int argc, char** argv) {
  std::vector<char*> args{argv[0], const_cast<char*>("train")};
  args.insert(args.end(), argv + 1, argv + argc);
  return dieselmpc::cli::run(static_cast<int>(args.size()), args.data());
}
