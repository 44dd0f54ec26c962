add_library(crushdem_state STATIC
  particle_store.cpp
  clump_store.cpp
)
target_link_libraries(crushdem_state PUBLIC crushdem_core crushdem_geometry PRIVATE crushdem_warnings)
