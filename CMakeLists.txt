cmake_minimum_required(VERSION 3.24)
project(flipsim VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(FLIPSIM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FLIPSIM_BUILD_BENCH "Build the Google Benchmark micro-benchmarks" ON)
option(FLIPSIM_WERROR "Treat warnings as errors" OFF)
option(FLIPSIM_FUZZ "Also build the libFuzzer binaries (clang; scripts/fuzz.sh)" OFF)
option(FLIPSIM_SIMD "Vectorized particle kernels with Google Highway (libhwy-dev); OFF: scalar code only" ON)
option(FLIPSIM_CORE_ONLY "Only the solver core, io and their tests: no OpenVDB, Embree or CLI (the TSan build)" OFF)

# Position-independent objects: the installed shared library and the Python module are made of
# the same archives as the flipsim program.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

include(cmake/warnings.cmake)

find_package(TBB REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)

if(FLIPSIM_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "FLIPSIM_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()

add_subdirectory(src/flipsim)
add_subdirectory(src/io)
if(FLIPSIM_CORE_ONLY)
  enable_testing()
  add_subdirectory(tests)
  return()
endif()
add_subdirectory(src/surface)
add_subdirectory(src/whitewater)
add_subdirectory(src/render)
add_subdirectory(src/runner)
add_subdirectory(src/cli)
add_subdirectory(src/python)

# The Blender add-on as Blender's add-on installer takes it: build/flipsim_blender.zip.
file(GLOB FLIPSIM_BLENDER_FILES ${PROJECT_SOURCE_DIR}/blender/flipsim_blender/*.py)
add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/flipsim_blender.zip
                   COMMAND ${CMAKE_COMMAND} -E tar cf ${PROJECT_BINARY_DIR}/flipsim_blender.zip --format=zip flipsim_blender
                   WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/blender
                   DEPENDS ${FLIPSIM_BLENDER_FILES}
                   COMMENT "Zipping the Blender add-on")
add_custom_target(flipsim_blender_zip ALL DEPENDS ${PROJECT_BINARY_DIR}/flipsim_blender.zip)

if(FLIPSIM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  add_subdirectory(fuzz)
endif()
if(FLIPSIM_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  endif()
endif()
