cmake_minimum_required(VERSION 3.25)
project(crushdem VERSION 0.1.0 LANGUAGES CXX)

# crushdem: DEM engine and analysis toolkit for crushable granular materials.
# Each folder of src/ is one module (see ../shared/DESIGN.md section 2) built as
# its own static library, so the dependency direction is visible in the build:
# core <- io <- packing/analysis <- cli.  Sources are listed, never globbed.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(CRUSHDEM_WERROR "Treat compiler warnings as errors (CI)" OFF)
option(CRUSHDEM_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
option(CRUSHDEM_BUILD_TESTS "Build the unit and physics tests" ON)
option(CRUSHDEM_BUILD_BENCH "Build the Google Benchmark kernels" ON)
# crushdem is built from source on the machine that runs it, so by default it
# uses that machine's instruction set (FMA/AVX2 give ~7% on the contact kernel,
# docs/benchmarks.md). Turn off for a binary that must run on other x86-64 CPUs.
option(CRUSHDEM_NATIVE "Optimise for the build machine's CPU (-march=native)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(OpenMP REQUIRED)

add_library(crushdem_warnings INTERFACE)
target_compile_options(crushdem_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                                                   -Wnon-virtual-dtor -Wold-style-cast)
if(CRUSHDEM_WERROR)
  target_compile_options(crushdem_warnings INTERFACE -Werror)
endif()
# sqrt without the errno branch (IEEE results are unchanged; nothing reads errno).
target_compile_options(crushdem_warnings INTERFACE -fno-math-errno)
include(CheckCXXCompilerFlag)
if(CRUSHDEM_NATIVE)
  check_cxx_compiler_flag(-march=native CRUSHDEM_HAS_MARCH_NATIVE)
  if(CRUSHDEM_HAS_MARCH_NATIVE)
    target_compile_options(crushdem_warnings INTERFACE -march=native)
  endif()
endif()
if(CRUSHDEM_SANITIZE)
  target_compile_options(crushdem_warnings INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(crushdem_warnings INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(src)
add_subdirectory(tools)

if(CRUSHDEM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(CRUSHDEM_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
