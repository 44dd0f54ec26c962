// Google Benchmark: one build of the hierarchical-grid broad phase (grid +
// sorted candidate list), reported as ns per particle.
//   build/release/bench/bench_broad_phase --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true   (one command line)
// Cases (docs/broad-phase.md):
//  - BM_BuildSizeRatio: N = 20,000, diameters log-uniform in [2 mm, 2 mm * ratio],
//    skin 0.5 mm (a quarter of the smallest diameter), centres uniform in a cube
//    sized for a nominal solid fraction of 0.6 (overlaps allowed);
//  - BM_BuildMonoBed: 20,000 spheres of d = 2 mm, skin 0.5 mm, on a jittered
//    FCC lattice at solid fraction 0.6 (a settled-bed stand-in), 1 and 2 threads;
//  - BM_NeedsRebuild: the per-step displacement check on the mono bed.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "crushdem/contact/broad_phase.hpp"

namespace {

using crushdem::contact::BroadPhase;
using crushdem::contact::BroadPhaseSettings;
using crushdem::contact::SphereView;

constexpr double kPi = 3.14159265358979323846;
constexpr double kSkin = 0.5e-3;  // [m]
constexpr std::size_t kCount = 20000;

struct Spheres {
  std::vector<double> x, y, z, r;
  [[nodiscard]] SphereView view() const { return {x.data(), y.data(), z.data(), r.data(), x.size()}; }
};

Spheres log_uniform_cloud(std::size_t n, double ratio, double phi, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Spheres s;
  double volume = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double radius = 1e-3 * std::exp(unit(rng) * std::log(ratio));
    s.r.push_back(radius);
    volume += 4.0 / 3.0 * kPi * radius * radius * radius;
  }
  const double side = std::cbrt(volume / phi);
  for (std::size_t i = 0; i < n; ++i) {
    s.x.push_back(side * unit(rng));
    s.y.push_back(side * unit(rng));
    s.z.push_back(side * unit(rng));
  }
  return s;
}

Spheres mono_bed(std::size_t n, std::uint64_t seed) {
  // FCC at solid fraction 0.6: cube edge a with 4 spheres of d = 2 mm per a^3.
  const double radius = 1e-3;
  const double a = std::cbrt(4 * 4.0 / 3.0 * kPi * radius * radius * radius / 0.6);
  const auto cells = static_cast<int>(std::ceil(std::cbrt(static_cast<double>(n) / 4)));
  const double basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.05 * radius, 0.05 * radius);
  Spheres s;
  for (int k = 0; k < cells && s.x.size() < n; ++k) {
    for (int j = 0; j < cells && s.x.size() < n; ++j) {
      for (int i = 0; i < cells && s.x.size() < n; ++i) {
        for (const auto& b : basis) {
          if (s.x.size() == n) break;
          s.x.push_back((i + b[0]) * a + jitter(rng));
          s.y.push_back((j + b[1]) * a + jitter(rng));
          s.z.push_back((k + b[2]) * a + jitter(rng));
          s.r.push_back(radius);
        }
      }
    }
  }
  return s;
}

void report(benchmark::State& state, const BroadPhase& broad, std::size_t n) {
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * n));
  state.counters["time/particle"] =  // printed with its SI prefix, e.g. 130ns
      benchmark::Counter(static_cast<double>(state.iterations() * n),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["pairs/particle"] =
      static_cast<double>(broad.pairs().size()) / static_cast<double>(n);
  state.counters["levels"] = broad.levels();
  state.counters["hashed"] = broad.hashed_levels();
}

void BM_BuildSizeRatio(benchmark::State& state) {
  const Spheres s = log_uniform_cloud(kCount, static_cast<double>(state.range(0)), 0.6, 42);
  BroadPhase broad({kSkin, static_cast<int>(state.range(1))});
  broad.build(s.view());  // warm the buffers: later builds allocate nothing
  for (auto _ : state) {
    broad.build(s.view());
    benchmark::DoNotOptimize(broad.pairs().data());
  }
  report(state, broad, kCount);
}
BENCHMARK(BM_BuildSizeRatio)
    ->ArgsProduct({{1, 4, 10, 20, 100, 1000}, {1}})
    ->Args({20, 2})
    ->ArgNames({"ratio", "threads"})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

void BM_BuildMonoBed(benchmark::State& state) {
  const Spheres s = mono_bed(kCount, 7);
  BroadPhase broad({kSkin, static_cast<int>(state.range(0))});
  broad.build(s.view());
  for (auto _ : state) {
    broad.build(s.view());
    benchmark::DoNotOptimize(broad.pairs().data());
  }
  report(state, broad, kCount);
}
BENCHMARK(BM_BuildMonoBed)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMicrosecond)->UseRealTime();

void BM_NeedsRebuild(benchmark::State& state) {
  const Spheres s = mono_bed(kCount, 7);
  BroadPhase broad({kSkin, 1});
  broad.build(s.view());
  for (auto _ : state) benchmark::DoNotOptimize(broad.needs_rebuild(s.view()));
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kCount));
}
BENCHMARK(BM_NeedsRebuild)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
