// dieselmpc: one command line for the whole pipeline; the commands are in commands.cpp.
#include "dieselmpc/cli/cli.hpp"

int main(int argc, char** argv) { return dieselmpc::cli::run(argc, argv); }
