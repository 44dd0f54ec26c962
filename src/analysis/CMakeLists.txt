add_library(crushdem_analysis STATIC
  packing_analysis.cpp
)
target_link_libraries(crushdem_analysis PUBLIC crushdem_core PRIVATE crushdem_warnings)
