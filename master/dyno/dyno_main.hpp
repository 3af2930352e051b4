#pragma once

namespace dieselmpc::dyno {
// `dieselmpc dyno`: argv[0] is the subcommand name. Exit status 0, 1 (a point or the transient failed; the
// files keep what was computed), 2 (command-line mistake, thrown as cli::UsageError).
int dyno_main(int argc, char** argv);
}  // namespace dieselmpc::dyno
