// The four product units (DieselAirpath, EmissionsNN, EmissionsPhysics, HierarchicalMPC) linked into the test
// binary and run without dlopen (master/import/include/dieselmpc/import/in_process.hpp): for suites whose subject
// is a closed loop through the master, not the FMU binaries (those keep loading the archives). Link
// dieselmpc::test_in_process_units.
#pragma once

#include <memory>
#include <string>

#include "dieselmpc/import/fmu.hpp"
#include "dieselmpc/import/in_process.hpp"

namespace dieselmpc::test_support {

// While it lives, an FMU file that is this build's product archive (DMPC_TEST_FMU_DIR/<Name>.fmu, also through a
// link to it) loads as the unit linked into this binary, wherever the process loads FMUs (Fmu::load, so systems
// and every pipeline step): the model description and resources of the unpacked DMPC_TEST_FMU_DIR/<Name>/, the
// archive's name in messages, the same adapter and state machine. Any other file (a copy, an edited or foreign
// FMU) and isolated loads still load from the archive. Make it before threads load FMUs (e.g. at namespace scope).
class UnitsInProcess {
public:
  UnitsInProcess();
  ~UnitsInProcess();  // puts back what served before
  UnitsInProcess(const UnitsInProcess&) = delete;
  UnitsInProcess& operator=(const UnitsInProcess&) = delete;

private:
  master::InProcessProvider previous_;
};

// The product unit `name` ("DieselAirpath", ...) as an in-process Fmu.
std::shared_ptr<master::Fmu> in_process_unit(const std::string& name);

}  // namespace dieselmpc::test_support
