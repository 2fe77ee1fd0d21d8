# A program that drives flipsim through its installed package:
#   cmake --install build --prefix P
#   cmake -S examples/minimal -B build-example -DCMAKE_PREFIX_PATH=P && cmake --build build-example
#   build-example/flipsim_minimal [scene.json]
cmake_minimum_required(VERSION 3.24)
project(flipsim_minimal LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(flipsim REQUIRED)
add_executable(flipsim_minimal main.cpp)
target_link_libraries(flipsim_minimal PRIVATE flipsim::flipsim)
