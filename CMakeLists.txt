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

include(cmake/warnings.cmake)

find_package(TBB REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)

add_subdirectory(src/flipsim)
add_subdirectory(src/io)
add_subdirectory(src/cli)

if(FLIPSIM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FLIPSIM_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  endif()
endif()
