// Where the `dieselmpc` command finds its data at run time: resources/ (calibration, tunings, systems,
// LPV tables, ...), cycles/ (drive cycles) and fmus/ (the built FMU archives). No path of the build
// machine is compiled into a shipped binary; the folder is found when the program runs:
//
//   1. $DIESELMPC_DATA_DIR, when set (a folder with resources/, cycles/, fmus/);
//   2. else the nearest of the executable's folder and its ancestors that holds share/dieselmpc/:
//      in the build tree that is <build>/share/dieselmpc (CMake links its resources/ and cycles/ to
//      the source tree and fmus/ to <build>/fmus), in an installation <prefix>/share/dieselmpc
//      (cmake --install puts the data there and the command in <prefix>/bin);
//   3. else the current folder (a checkout's root has resources/ and cycles/).
//
// Paths are returned with symbolic links resolved, so they read as the files' real places.
#pragma once

#include <filesystem>
#include <string>

namespace dieselmpc::datadir {

// The data folder as found by the rules above, and a one-line account of how it was found (for
// messages: "from $DIESELMPC_DATA_DIR", "beside the executable /x/bin/dieselmpc", ...).
struct Found {
  std::filesystem::path dir;
  std::string how;
};
// Throws std::runtime_error when $DIESELMPC_DATA_DIR is set but is not a folder (a typo must not
// silently pick other data).
Found find();

std::filesystem::path data_dir();       // find().dir
std::filesystem::path resources_dir();  // <data>/resources
std::filesystem::path cycles_dir();     // <data>/cycles
std::filesystem::path fmu_dir();        // <data>/fmus

}  // namespace dieselmpc::datadir
