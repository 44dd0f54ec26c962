add_library(crushdem_core STATIC
  error.cpp
  stop_request.cpp
)
target_include_directories(crushdem_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(crushdem_core PUBLIC Eigen3::Eigen PRIVATE crushdem_warnings)
