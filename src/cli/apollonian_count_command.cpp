// `crushdem apollonian-count`: streaming counts N(r > r_min) of the size-threshold
// 3D Apollonian packing at log-spaced thresholds, and the fractal dimension D
// from N ~ C r_min^-D (include/crushdem/packing/apollonian_count.hpp,
// docs/apollonian-count.md). Nothing is stored, so memory is constant; time
// grows as r_min^-D.
//
// Order of work (STYLE.md point 11): options are checked (including the run
// time estimate), the output directory is created and checked, and only then
// does the walk start.
#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/io/atomic_file.hpp"
#include "crushdem/packing/apollonian_count.hpp"

namespace crushdem::cli {

namespace {

struct CountOptions {
  double min_radius = 2e-4;  // smallest threshold [unit-sphere radii]; ~70 s on 2 cores
  double max_radius = 0.1;   // largest threshold
  int thresholds_per_decade = 10;
  int threads = 0;            // 0 = OpenMP default
  double fit_decades = 2.0;   // fit over the last decades
  std::filesystem::path out;  // empty: print only
  bool force = false;
};

// Measured on the 2-core development machine (docs/apollonian-count.md): the
// walk visits ~1.57 configurations per sphere at ~35 ns each on one core, and
// N(r > 1e-3) = 43,198,877, so one core needs about 2.4 s * (1e-3 / r)^2.474.
// Deliberately not divided by more than the threads given.
double estimated_seconds(double min_radius, int threads) {
  const double one_core = 2.4 * std::pow(1e-3 / min_radius, 2.4739465);
  return one_core / std::max(1, threads);
}

constexpr double kRefuseAboveSeconds = 3600.0;

void validate(const CountOptions& options) {
  const std::string source = "command line";
  if (!(options.min_radius > 0.0 && options.min_radius < 1.0)) {
    throw InputError(source, "--min-radius", fmt::format("{}", options.min_radius),
                     "a radius in (0, 1) in units of the initial unit spheres");
  }
  if (!(options.max_radius > options.min_radius && options.max_radius < 1.0)) {
    throw InputError(source, "--max-radius", fmt::format("{}", options.max_radius),
                     fmt::format("a radius in (--min-radius = {}, 1)", options.min_radius));
  }
  if (options.thresholds_per_decade < 1 || options.thresholds_per_decade > 1000) {
    throw InputError(source, "--thresholds-per-decade",
                     std::to_string(options.thresholds_per_decade), "an integer in [1, 1000]");
  }
  if (options.threads < 0 || options.threads > 1024) {
    throw InputError(source, "--threads", std::to_string(options.threads),
                     "0 (OpenMP default) or a thread count in [1, 1024]");
  }
  if (!(options.fit_decades >= 0.5 && options.fit_decades <= 10.0)) {
    throw InputError(source, "--fit-decades", fmt::format("{}", options.fit_decades),
                     "a number of decades in [0.5, 10] (D is estimated only when the thresholds "
                     "span at least max(2, --fit-decades) decades)");
  }
  const double seconds =
      estimated_seconds(options.min_radius, options.threads > 0 ? options.threads : 1);
  if (seconds > kRefuseAboveSeconds && !options.force) {
    throw InputError(
        source, "--min-radius", fmt::format("{}", options.min_radius),
        fmt::format("a radius whose estimated run time is under {:.0f} s; this one is estimated at "
                    "{:.3g} s (2.4 s * (1e-3 / r)^2.474 / threads on the 2-core development "
                    "machine), pass --force to run it anyway",
                    kRefuseAboveSeconds, seconds));
  }
}

void run(const CountOptions& options) {
  validate(options);
  if (!options.out.empty()) io::ensure_writable_directory(options.out, "--out");

  packing::ApollonianCountSettings settings;
  settings.min_radii = packing::log_spaced_radii(options.max_radius, options.min_radius,
                                                 options.thresholds_per_decade);
  settings.threads = options.threads;
  const auto result = packing::count_apollonian_spheres(settings);
  const bool can_fit = std::log10(options.max_radius / options.min_radius) >=
                       std::max(2.0, options.fit_decades) - 1e-9;

  fmt::print("{:>14} {:>16}\n", "r_min", "N(r > r_min)");
  for (const auto& c : result.counts) fmt::print("{:>14.6e} {:>16}\n", c.min_radius, c.count);
  fmt::print("configurations visited: {}, threads: {}, wall time: {:.2f} s\n",
             result.configurations, result.threads, result.seconds);

  nlohmann::json summary{{"min_radius", options.min_radius},
                         {"max_radius", options.max_radius},
                         {"thresholds_per_decade", options.thresholds_per_decade},
                         {"threads", result.threads},
                         {"configurations", result.configurations},
                         {"wall_seconds", result.seconds},
                         {"reference_dimension", 2.4739465},
                         {"reference", "Borkovec, De Paris & Peikert 1994"}};
  if (can_fit) {
    const auto estimate = packing::estimate_fractal_dimension(result.counts, options.fit_decades);
    fmt::print(
        "fractal dimension D = {:.5f} +- {:.5f} (fit over r_min in [{:.3g}, {:.3g}]; "
        "smaller-r half {:.5f}, one-decade slope spread {:.5f}; literature 2.4739465)\n",
        estimate.dimension, estimate.uncertainty, estimate.fit_smallest_radius,
        estimate.fit_largest_radius, estimate.half_range_dimension, estimate.slope_spread);
    nlohmann::json slopes = nlohmann::json::array();
    for (const auto& s : estimate.decade_slopes) {
      slopes.push_back({{"min_radius_large", s.min_radius_large},
                        {"min_radius_small", s.min_radius_small},
                        {"dimension", s.dimension}});
    }
    summary["dimension"] = estimate.dimension;
    summary["uncertainty"] = estimate.uncertainty;
    summary["fit_largest_radius"] = estimate.fit_largest_radius;
    summary["fit_smallest_radius"] = estimate.fit_smallest_radius;
    summary["half_range_dimension"] = estimate.half_range_dimension;
    summary["slope_spread"] = estimate.slope_spread;
    summary["decade_slopes"] = slopes;
  } else {
    fmt::print(
        "fractal dimension: not estimated (needs thresholds spanning max(2, --fit-decades) "
        "decades)\n");
  }

  if (!options.out.empty()) {
    io::write_file_atomically(options.out / "counts.csv", [&result](std::ostream& os) {
      os << "r_min,count\n";
      for (const auto& c : result.counts) os << fmt::format("{:.17g},{}\n", c.min_radius, c.count);
    });
    io::write_file_atomically(options.out / "dimension.json",
                              [&summary](std::ostream& os) { os << summary.dump(2) << '\n'; });
  }
}

}  // namespace

void register_apollonian_count(CLI::App& app) {
  auto options = std::make_shared<CountOptions>();
  CLI::App* cmd = app.add_subcommand(
      "apollonian-count",
      "Count the spheres of size-threshold 3D Apollonian packings without storing them "
      "(Coxeter-group walk) and estimate the fractal dimension D from N(r > r_min) ~ r_min^-D");
  cmd->add_option("--min-radius", options->min_radius,
                  "smallest threshold r_min, in unit-sphere radii (0 < r < 1)")
      ->capture_default_str();
  cmd->add_option("--max-radius", options->max_radius, "largest threshold")->capture_default_str();
  cmd->add_option("--thresholds-per-decade", options->thresholds_per_decade,
                  "log-spaced thresholds per decade")
      ->capture_default_str();
  cmd->add_option("--threads", options->threads, "OpenMP threads (0 = default)")
      ->capture_default_str();
  cmd->add_option("--fit-decades", options->fit_decades,
                  "fit D over this many decades at the small-r end")
      ->capture_default_str();
  cmd->add_option("--out", options->out, "directory for counts.csv and dimension.json");
  cmd->add_flag("--force", options->force, "run even when the estimated time exceeds an hour");
  cmd->callback([options] { run(*options); });
}

}  // namespace crushdem::cli
