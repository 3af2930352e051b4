# The master: import/, system/, algorithm/, observers/, common/, cli/, plus one folder per pipeline
# step (calibrate/, train/, ...), each added automatically.

# A pipeline step links its library into the `dieselmpc` command with
#   dieselmpc_add_cli_library(<its library target>)
# (and adds its line to the table in cli/subcommands.cpp). Deferred to the end of the configure
# step, so it works whether the step's folder sorts before or after cli/.
function(dieselmpc_add_cli_library target)
  # A deferred call evaluates its arguments when it runs, outside this function, so the target
  # name is baked in through EVAL now.
  cmake_language(EVAL CODE
    "cmake_language(DEFER DIRECTORY [[${CMAKE_SOURCE_DIR}]] CALL target_link_libraries dieselmpc PRIVATE [[${target}]])")
endfunction()

dieselmpc_add_child_dirs()
