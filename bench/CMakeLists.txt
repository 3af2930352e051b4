# The benches, one folder per area; each stands on the libraries (never on tests/ sources).
add_subdirectory(dieselairpath)
add_subdirectory(emissionsnn)
add_subdirectory(hierarchicalmpc)
add_subdirectory(identify)
add_subdirectory(master)
add_subdirectory(paper)
