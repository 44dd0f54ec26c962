add_library(crushdem_io STATIC
  atomic_file.cpp
  csv.cpp
  vtu.cpp
)
target_link_libraries(crushdem_io PUBLIC crushdem_core PRIVATE crushdem_warnings fmt::fmt nlohmann_json::nlohmann_json)

# The io that knows the engine's types: the TOML run config (-> SimulationSettings)
# and the binary checkpoints of a Simulation. A library of its own so that the
# dependency stays one way: crushdem_io_simulation -> crushdem_engine -> ...,
# while neither the engine nor crushdem_io depend on it (DESIGN.md section 1).
add_library(crushdem_io_simulation STATIC
  run_config.cpp
  checkpoint.cpp
)
target_link_libraries(crushdem_io_simulation PUBLIC crushdem_engine crushdem_io crushdem_core
                      PRIVATE crushdem_warnings fmt::fmt tomlplusplus::tomlplusplus)
