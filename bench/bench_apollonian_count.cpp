// Kernel benchmark of the streaming Apollonian threshold counter: the Coxeter
// walk to r_min, reported as configurations (tree nodes) per second. The
// accuracy run of docs/apollonian-count.md is
//   crushdem apollonian-count --min-radius 2e-4 --threads 2
// which took 70 s on the 2-core development machine (shared).
#include <benchmark/benchmark.h>

#include "crushdem/packing/apollonian_count.hpp"

namespace {

void BM_ApollonianCount(benchmark::State& state) {
  crushdem::packing::ApollonianCountSettings settings;
  settings.min_radii =
      crushdem::packing::log_spaced_radii(0.1, 1.0 / static_cast<double>(state.range(0)), 10);
  settings.threads = static_cast<int>(state.range(1));
  std::uint64_t configurations = 0;
  std::uint64_t spheres = 0;
  for (auto _ : state) {
    const auto result = crushdem::packing::count_apollonian_spheres(settings);
    configurations += result.configurations;
    spheres = result.counts.back().count;
    benchmark::DoNotOptimize(spheres);
  }
  state.counters["configurations/s"] =
      benchmark::Counter(static_cast<double>(configurations), benchmark::Counter::kIsRate);
  state.counters["spheres"] = static_cast<double>(spheres);
}

// Args: {1 / r_min, threads}.
BENCHMARK(BM_ApollonianCount)
    ->Args({100, 1})
    ->Args({1000, 1})
    ->Args({1000, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
