// One line per unit, in one of its .cpp files:  DIESELMPC_FMU_UNIT(my_ns::MyUnit)
// It defines the unit's own factory, dieselmpc::fmu::unit_factory_<modelIdentifier> (dieselmpc_add_fmu passes
// the identifier as DIESELMPC_FMU_MODEL_IDENTIFIER). The class must have a constructor taking
// const dieselmpc::fmu::UnitContext&. Each unit's factory has its own name, so several units can be linked into
// one process and run there without dlopen (master/import/include/dieselmpc/import/in_process.hpp); the FMU
// library and the modelDescription generator, which hold one unit, reach it as create_unit (DIESELMPC_FMU_ENTRY,
// in a file the build generates per FMU).
#pragma once

#include <memory>

#include "dieselmpc/fmu/unit.hpp"

namespace dieselmpc::fmu {
using UnitFactory = std::unique_ptr<Unit> (*)(const UnitContext& ctx);
// The unit of this FMU library or generator: defined by DIESELMPC_FMU_ENTRY once per FMU.
std::unique_ptr<Unit> create_unit(const UnitContext& ctx);
}  // namespace dieselmpc::fmu

#define DIESELMPC_FMU_CAT_(a, b) a##b
#define DIESELMPC_FMU_CAT(a, b) DIESELMPC_FMU_CAT_(a, b)
// The factory of the unit with model identifier `id`, e.g. DIESELMPC_FMU_FACTORY(EmissionsNN).
#define DIESELMPC_FMU_FACTORY(id) ::dieselmpc::fmu::DIESELMPC_FMU_CAT(unit_factory_, id)
// Declares it, at namespace scope, where code linking the unit's objects calls it.
#define DIESELMPC_FMU_DECLARE_FACTORY(id)                                                         \
  namespace dieselmpc::fmu {                                                                      \
  std::unique_ptr<Unit> DIESELMPC_FMU_CAT(unit_factory_, id)(const UnitContext& ctx);             \
  }

#define DIESELMPC_FMU_UNIT(UnitClass)                                                             \
  DIESELMPC_FMU_DECLARE_FACTORY(DIESELMPC_FMU_MODEL_IDENTIFIER)                                   \
  std::unique_ptr<::dieselmpc::fmu::Unit> dieselmpc::fmu::DIESELMPC_FMU_CAT(                     \
      unit_factory_, DIESELMPC_FMU_MODEL_IDENTIFIER)(                                             \
      const ::dieselmpc::fmu::UnitContext& ctx) {                                                 \
    return std::make_unique<UnitClass>(ctx);                                                      \
  }

// create_unit as unit `id`'s factory (the generated per-FMU file of cmake/DieselmpcFmu.cmake).
#define DIESELMPC_FMU_ENTRY(id)                                                                   \
  DIESELMPC_FMU_DECLARE_FACTORY(id)                                                               \
  std::unique_ptr<::dieselmpc::fmu::Unit> dieselmpc::fmu::create_unit(                            \
      const ::dieselmpc::fmu::UnitContext& ctx) {                                                 \
    return DIESELMPC_FMU_FACTORY(id)(ctx);                                                        \
  }
