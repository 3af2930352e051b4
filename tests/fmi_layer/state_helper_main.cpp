// Child process for the cross-process FMU state test: loads the FMU, deserializes a state
// written by another process, restores it into a fresh instance and continues stepping.
// usage: fmi_layer_state_helper <so> <guid> <resource-uri> <state-file> <vr_u> <vr_y> <n> <h>
// Prints one output value per step as a hex float (exact).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <vector>

#include "dieselmpc/test_support/fmu_loader.hpp"

int main(int argc, char** argv) {
  if (argc != 9) {
    std::fprintf(stderr, "usage: %s so guid uri state vr_u vr_y n h\n", argv[0]);
    return 2;
  }
  try {
    dieselmpc::test_support::Fmi2Library lib(argv[1]);
    dieselmpc::test_support::LogSink sink;
    auto cb = dieselmpc::test_support::callbacks_for(&sink);
    fmi2Component c = lib.fmi2Instantiate("child", fmi2CoSimulation, argv[2], argv[3], &cb, 0, 0);
    if (c == nullptr) {
      std::fprintf(stderr, "instantiate failed:\n%s", sink.all().c_str());
      return 1;
    }
    std::ifstream in(argv[4], std::ios::binary);
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    fmi2FMUstate s = nullptr;
    if (lib.fmi2DeSerializeFMUstate(c, bytes.data(), bytes.size(), &s) != fmi2OK ||
        lib.fmi2SetFMUstate(c, s) != fmi2OK) {
      std::fprintf(stderr, "restore failed:\n%s", sink.all().c_str());
      return 1;
    }
    double t = 0;
    if (lib.fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t) != fmi2OK) return 1;
    const fmi2ValueReference vr_u = static_cast<fmi2ValueReference>(std::atoi(argv[5]));
    const fmi2ValueReference vr_y = static_cast<fmi2ValueReference>(std::atoi(argv[6]));
    const int n = std::atoi(argv[7]);
    const double h = std::strtod(argv[8], nullptr);
    for (int k = 0; k < n; ++k) {
      const double u = std::cos(0.37 * k);
      double y = 0;
      if (lib.fmi2SetReal(c, &vr_u, 1, &u) != fmi2OK || lib.fmi2DoStep(c, t, h, fmi2True) != fmi2OK ||
          lib.fmi2GetReal(c, &vr_y, 1, &y) != fmi2OK) {
        std::fprintf(stderr, "step %d failed:\n%s", k, sink.all().c_str());
        return 1;
      }
      t += h;
      std::printf("%a\n", y);
    }
    lib.fmi2FreeFMUstate(c, &s);
    lib.fmi2FreeInstance(c);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
