add_library(crushdem_io STATIC
  atomic_file.cpp
  csv.cpp
  vtk.cpp
)
target_link_libraries(crushdem_io PUBLIC crushdem_core PRIVATE crushdem_warnings fmt::fmt nlohmann_json::nlohmann_json)
