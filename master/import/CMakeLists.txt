# FMU import: archive extraction, modelDescription.xml parsing, library binding, instances.
add_library(dmpc_import STATIC src/archive.cpp src/model_description.cpp src/binding.cpp src/fmu.cpp src/isolation.cpp)
target_include_directories(dmpc_import PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# The model description (representation, parser, FMI rules, schema validation) is modelDescription/'s.
target_link_libraries(dmpc_import PUBLIC fmi2_api dieselmpc_md_xml PRIVATE PkgConfig::LIBZIP PkgConfig::LIBXML2 ${CMAKE_DL_LIBS})
target_include_directories(dmpc_import PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
