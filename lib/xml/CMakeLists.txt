# Hardened libxml2 reading shared by every XML file the project parses (model descriptions, SSP files).
add_library(dmpc_xml STATIC src/xml_dom.cpp)
add_library(dieselmpc::xml ALIAS dmpc_xml)
target_include_directories(dmpc_xml PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dmpc_xml PUBLIC PkgConfig::LIBXML2)  # xml_dom.hpp exposes libxml2 types
target_compile_features(dmpc_xml PUBLIC cxx_std_20)
