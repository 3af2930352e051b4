#include "dieselmpc/test_support/in_process_units.hpp"

#include <array>
#include <stdexcept>
#include <string>
#include <system_error>

#include "dieselmpc/import/in_process.hpp"
#include "dieselmpc/test_paths.hpp"

DIESELMPC_FMU_DECLARE_FACTORY(DieselAirpath)
DIESELMPC_FMU_DECLARE_FACTORY(EmissionsNN)
DIESELMPC_FMU_DECLARE_FACTORY(EmissionsPhysics)
DIESELMPC_FMU_DECLARE_FACTORY(HierarchicalMPC)

namespace fs = std::filesystem;

namespace dieselmpc::test_support {
namespace {

struct LinkedUnit {
  const char* name;  // model name = model identifier = archive name for the product FMUs
  master::Fmi2Api (*api)();
};
constexpr std::array<LinkedUnit, 4> kUnits{{
    {"DieselAirpath", &master::in_process_api<DIESELMPC_FMU_FACTORY(DieselAirpath)>},
    {"EmissionsNN", &master::in_process_api<DIESELMPC_FMU_FACTORY(EmissionsNN)>},
    {"EmissionsPhysics", &master::in_process_api<DIESELMPC_FMU_FACTORY(EmissionsPhysics)>},
    {"HierarchicalMPC", &master::in_process_api<DIESELMPC_FMU_FACTORY(HierarchicalMPC)>},
}};

const fs::path kFmuDir = DMPC_TEST_FMU_DIR;

std::shared_ptr<master::Fmu> make(const LinkedUnit& u, const fs::path& label, const master::LoadOptions& options) {
  return master::Fmu::in_process(kFmuDir / u.name, u.api(), label.string(), options);
}

}  // namespace

std::shared_ptr<master::Fmu> in_process_unit(const std::string& name) {
  for (const auto& u : kUnits)
    if (name == u.name) return make(u, kFmuDir / (name + ".fmu"), {});
  throw std::invalid_argument("in_process_unit: no linked unit named '" + name + "'");
}

UnitsInProcess::UnitsInProcess()
    : previous_(master::serve_in_process([](const fs::path& fmu_file, const master::LoadOptions& options)
                                             -> std::shared_ptr<master::Fmu> {
        std::error_code ec;
        const fs::path file = fs::canonical(fmu_file, ec);
        if (ec) return nullptr;
        for (const auto& u : kUnits)
          if (file == fs::canonical(kFmuDir / (std::string(u.name) + ".fmu"), ec) && !ec) return make(u, fmu_file, options);
        return nullptr;
      })) {}

UnitsInProcess::~UnitsInProcess() { master::serve_in_process(std::move(previous_)); }

}  // namespace dieselmpc::test_support
