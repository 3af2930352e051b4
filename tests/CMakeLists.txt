# The test suites, listed in order (the shared kit first).
foreach(dir IN ITEMS support calibrate cycles datadir dieselairpath dyno emissionsnn emissionsphysics fixtures fmi_layer
                     hierarchicalmpc identify kpi layering master paper plot retarget study sweep systems vendor_plant)
  add_subdirectory(${dir})
endforeach()
