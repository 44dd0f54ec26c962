add_library(crushdem_geometry STATIC
  mass_properties.cpp
  shape_template.cpp
  shape_file.cpp
)
target_link_libraries(crushdem_geometry PUBLIC crushdem_core
                      PRIVATE crushdem_warnings fmt::fmt tomlplusplus::tomlplusplus)
