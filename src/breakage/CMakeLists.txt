add_library(crushdem_breakage STATIC
  strength.cpp
  splitting.cpp
  settings.cpp
)
target_link_libraries(crushdem_breakage PUBLIC crushdem_core crushdem_geometry crushdem_state
                      PRIVATE crushdem_warnings)
