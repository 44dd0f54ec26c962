add_library(crushdem_contact STATIC
  broad_phase.cpp
)
target_link_libraries(crushdem_contact PUBLIC crushdem_core
                      PRIVATE crushdem_warnings OpenMP::OpenMP_CXX)

# Contact store and contact laws (the narrow phase and force kernels).
target_sources(crushdem_contact PRIVATE
  contact_store.cpp
  contact_law_registry.cpp
  laws/linear.cpp
  laws/hertz_mindlin.cpp
)
target_link_libraries(crushdem_contact PUBLIC crushdem_state PRIVATE fmt::fmt)
