# Layer 0: the shared formats every other layer reads (docs/CONTRIBUTING.md). A library here uses only
# other libraries here (and third-party packages), listed in dependency order. Each is dmpc_<name> with the
# alias dieselmpc::<name>; its PUBLIC include folder is its own include/ (headers dieselmpc/<name>/*.hpp).
# Everything here may be linked into an FMU shared object, so it is position-independent.
add_subdirectory(signals)      # the contract's variable names (header only)
add_subdirectory(text)         # number formatting, bounded reading of a named file
add_subdirectory(csv)          # CSV tables
add_subdirectory(xml)          # hardened libxml2 reading (model descriptions, SSP files)
add_subdirectory(calibration)  # the calibration tables (baseline_calibration.csv)
add_subdirectory(lpv)          # the LPV table and its file (resources/lpv/lpv*.txt)
add_subdirectory(nnweights)    # the EmissionsNN weights file
add_subdirectory(kpi)          # KPIs of a run
add_subdirectory(datadir)      # where the command finds its data at run time (not a format: no FMU links it)
