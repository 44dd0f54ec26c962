# Google Benchmark kernels; whole-run benchmarks are scripts beside them.

add_executable(bench_apollonian_count bench_apollonian_count.cpp)
target_link_libraries(bench_apollonian_count PRIVATE crushdem_packing crushdem_warnings
                      benchmark::benchmark)

add_executable(bench_apollonian bench_apollonian.cpp)
target_link_libraries(bench_apollonian PRIVATE crushdem_packing crushdem_warnings benchmark::benchmark)

add_executable(bench_broad_phase bench_broad_phase.cpp)
target_link_libraries(bench_broad_phase PRIVATE crushdem_contact crushdem_warnings benchmark::benchmark)
