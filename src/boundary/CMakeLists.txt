# Boundaries: planar walls (header-only, include/crushdem/boundary/plane_wall.hpp)
# and the triaxial cell's flexible membrane (docs/membrane.md).
add_library(crushdem_boundary STATIC
  membrane.cpp
)
target_link_libraries(crushdem_boundary PUBLIC crushdem_core crushdem_geometry
                      PRIVATE crushdem_warnings fmt::fmt)
