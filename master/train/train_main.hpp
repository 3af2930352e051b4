// Entry point of the `dieselmpc train` subcommand. argv[0] is the subcommand name ("train").
// Returns 0 on success, 1 on a failure while running (message on stderr), 2 on bad usage.
#pragma once

namespace dieselmpc::train {

int train_main(int argc, char** argv);

}  // namespace dieselmpc::train
