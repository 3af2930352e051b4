// One line per unit, in one of its .cpp files:  DIESELMPC_FMU_UNIT(my_ns::MyUnit)
// It defines the factory the adapter and the modelDescription generator call. The class must
// have a constructor taking const dieselmpc::fmu::UnitContext&.
#pragma once

#include <memory>

#include "dieselmpc/fmu/unit.hpp"

namespace dieselmpc::fmu {
// Defined by DIESELMPC_FMU_UNIT in exactly one translation unit of each FMU.
std::unique_ptr<Unit> create_unit(const UnitContext& ctx);
}  // namespace dieselmpc::fmu

#define DIESELMPC_FMU_UNIT(UnitClass)                                                   \
  std::unique_ptr<::dieselmpc::fmu::Unit> dieselmpc::fmu::create_unit(                  \
      const ::dieselmpc::fmu::UnitContext& ctx) {                                       \
    return std::make_unique<UnitClass>(ctx);                                            \
  }
