add_library(crushdem_engine STATIC
  simulation.cpp
  fragments.cpp
)
target_link_libraries(crushdem_engine PUBLIC crushdem_breakage crushdem_contact crushdem_boundary crushdem_state crushdem_core
                      PRIVATE crushdem_warnings OpenMP::OpenMP_CXX fmt::fmt)
