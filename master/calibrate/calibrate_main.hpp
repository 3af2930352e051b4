// Entry of the `dieselmpc calibrate` subcommand (argv[0] = "calibrate"); returns the exit status:
// 0 success, 1 a calibration or file error (message names the operating point or file:line), 2 usage error.
#pragma once

namespace dieselmpc::calibrate {
int calibrate_main(int argc, char** argv);
}
