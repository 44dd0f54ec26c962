# Experiments sit on top of the engine (DESIGN.md section 1): the run driver of
# `crushdem run` and its diagnostics. The engine never links this.
add_library(crushdem_experiment STATIC
  diagnostics.cpp
  run_driver.cpp
  contact_forces.cpp
  crushing.cpp
  triaxial.cpp
)
target_link_libraries(crushdem_experiment PUBLIC crushdem_io_simulation crushdem_engine crushdem_io
                      crushdem_packing crushdem_analysis crushdem_core PRIVATE crushdem_warnings fmt::fmt nlohmann_json::nlohmann_json)
