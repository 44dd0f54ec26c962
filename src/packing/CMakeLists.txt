add_library(crushdem_packing STATIC
  apollonian.cpp
  random_sample.cpp
)
target_link_libraries(crushdem_packing PUBLIC crushdem_core crushdem_geometry
                      PRIVATE crushdem_warnings OpenMP::OpenMP_CXX)
target_sources(crushdem_packing PRIVATE apollonian_count.cpp)
