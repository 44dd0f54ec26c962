add_library(crushdem_state STATIC
  particle_store.cpp
)
target_link_libraries(crushdem_state PUBLIC crushdem_core PRIVATE crushdem_warnings)
