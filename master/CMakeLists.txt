# The master, in dependency order: the core (import/, system/, algorithm/, observers/, common/), the
# pipeline steps as libraries, each exporting a run function with typed options (calibrate/, cycles/, ...),
# and on top cli/, the `dieselmpc` command table (the only folder naming every step).
add_subdirectory(common)     # UsageError, CPU time, file CRC-32
add_subdirectory(import)     # FMU import
add_subdirectory(system)     # SSP system, --fmu-dir resolution, the SSP archive
add_subdirectory(algorithm)  # stepping, exogenous inputs
add_subdirectory(observers)  # CSV recorder, progress, live KPIs; dmpc_master
add_subdirectory(plot)       # figures
add_subdirectory(check)      # `check`
add_subdirectory(simulate)   # `simulate`
add_subdirectory(calibrate)  # `calibrate`
add_subdirectory(cycles)     # cycles, scenarios and `cycle`
add_subdirectory(dyno)       # `dyno`
add_subdirectory(train)      # `train`
add_subdirectory(identify)   # `identify` (uses cycles, plot)
add_subdirectory(paper)      # `paper`, the study's tables and figures (uses cycles)
add_subdirectory(sweep)      # `sweep` (uses paper)
add_subdirectory(retarget)   # `retarget` (uses calibrate, dyno, train, identify, cycles)
add_subdirectory(cli)        # the `dieselmpc` executable
