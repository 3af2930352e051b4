# The project's one modelDescription.xml layer: written from a unit's declaration at build time,
# read from any FMU by the master's importer and `dieselmpc check`.
#  dieselmpc_md          : ModelDescription representation, writer, unit table, from_unit(),
#                          check_semantics()   (no third-party dependency: the generator links it)
#  dieselmpc_md_xml      : parse_model_description_*() and validate_against_schema() (libxml2 through lib/xml,
#                          hardened for third-party files)
#  dieselmpc_mdgen_main  : the generator's main(); dieselmpc_add_fmu() links it with the unit
add_library(dieselmpc_md STATIC
  src/model_description.cpp
  src/units.cpp
  src/writer.cpp
  src/from_unit.cpp
  src/check.cpp)
target_include_directories(dieselmpc_md PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dieselmpc_md PUBLIC dieselmpc_fmu_core)

add_library(dieselmpc_md_xml STATIC src/xml_io.cpp)
target_link_libraries(dieselmpc_md_xml PUBLIC dieselmpc_md dieselmpc::xml)  # md/xml_type.hpp exposes libxml2 types

add_library(dieselmpc_mdgen_main STATIC src/mdgen_main.cpp)
target_link_libraries(dieselmpc_mdgen_main PUBLIC dieselmpc_md)

dieselmpc_add_child_dirs()
