# Google Benchmark micro-benchmarks of single stages (the whole-substep benchmark is `flipsim bench`).
add_executable(flipsim_bench bench_stages.cpp)
target_link_libraries(flipsim_bench PRIVATE flipsim benchmark::benchmark_main flipsim_warnings)
