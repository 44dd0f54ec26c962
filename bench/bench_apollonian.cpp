// Google Benchmark: the Apollonian generator with its full contact graph.
//   build/release/bench/bench_apollonian --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true   (one command line)
// Reports spheres per second (items) for 7, 8 and 9 iterations on 1 and 2 threads.
#include <benchmark/benchmark.h>

#include "crushdem/packing/apollonian.hpp"

namespace {

void BM_ApollonianIterations(benchmark::State& state) {
  crushdem::packing::ApollonianSettings settings;
  settings.generations = static_cast<int>(state.range(0));
  settings.threads = static_cast<int>(state.range(1));
  std::size_t spheres = 0;
  for (auto _ : state) {
    const auto packing = crushdem::packing::generate_apollonian(settings);
    spheres = packing.particle_count();
    benchmark::DoNotOptimize(packing.neighbours.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * spheres));
  state.counters["spheres"] = static_cast<double>(spheres);
}
BENCHMARK(BM_ApollonianIterations)
    ->ArgsProduct({{7, 8, 9}, {1, 2}})
    ->ArgNames({"iterations", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_ApollonianMinRadius(benchmark::State& state) {
  crushdem::packing::ApollonianSettings settings;
  settings.schedule = crushdem::packing::ApollonianSchedule::min_radius;
  settings.min_radius = 0.01;
  settings.threads = 2;
  std::size_t spheres = 0;
  for (auto _ : state) {
    const auto packing = crushdem::packing::generate_apollonian(settings);
    spheres = packing.particle_count();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * spheres));
}
BENCHMARK(BM_ApollonianMinRadius)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
