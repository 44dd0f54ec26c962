// Streaming size-threshold counting: see include/crushdem/packing/apollonian_count.hpp
// for the Coxeter argument and docs/apollonian-count.md for the verification.
//
// The hot loop. A node holds the five curvatures of its Descartes
// configuration and their sum. For a slot t:
//   reduced   (l(w t) > l(w))        iff 3 k_t < sum
//   new curvature                    k_t' = sum - 2 k_t
//   new sum                          sum' = 2 sum - 3 k_t
//   canonical (t = max D_R(w t))     iff 3 k_s < sum' for every s > t
//   counted   (D_R(w t) = {t})       iff also 3 k_s < sum' for every s < t
// Every comparison has a margin of at least 0.55 (header), far above rounding.
#include "crushdem/packing/apollonian_count.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <functional>
#include <numeric>
#include <string>
#include <vector>

#include "crushdem/core/error.hpp"
#include "crushdem/packing/descartes.hpp"

namespace crushdem::packing {

namespace {

struct Node {
  std::array<double, 5> k;  // curvatures of the five slots [1/unit radius]
  double sum;               // k[0] + ... + k[4]
  int bin;                  // histogram bin of the newest sphere (see Walk)
};

Node root_node() {
  const auto config = initial_configuration();
  Node node{};
  node.sum = 0;
  for (int slot = 0; slot < 5; ++slot) {
    node.k[slot] = config[slot].k;
    node.sum += config[slot].k;
  }
  node.bin = 0;
  return node;
}

// Curvature bounds K_0 < K_1 < ... < K_{m-1} (K = 1/r_min). A sphere of
// curvature k goes into the first bin b with k < K_b; the walk prunes at
// K_{m-1}. Since curvatures grow along the tree a child's bin is found by
// stepping up from its parent's.
struct Bounds {
  std::vector<double> curvature;  // ascending
  [[nodiscard]] double max() const { return curvature.back(); }
};

// The canonical children of `node` as bit masks over the slots: `valid` (the
// children the walk enters) and `counted` (those whose descent set is {t}). The
// five slot tests are evaluated without branches: the walk is bound by branch
// mispredictions otherwise.
struct ChildMasks {
  unsigned valid;
  unsigned counted;
};

inline ChildMasks child_masks(const Node& node, double max_curvature) {
  const double sum = node.sum;
  std::array<double, 5> three_k{};
  for (int s = 0; s < 5; ++s) three_k[s] = 3.0 * node.k[s];
  // larger_after[t] = max_{s > t} 3 k_s, larger_before[t] = max_{s < t} 3 k_s
  std::array<double, 5> larger_after{};
  std::array<double, 5> larger_before{};
  larger_after[4] = -1e300;
  for (int t = 3; t >= 0; --t) larger_after[t] = std::max(larger_after[t + 1], three_k[t + 1]);
  larger_before[0] = -1e300;
  for (int t = 1; t < 5; ++t) larger_before[t] = std::max(larger_before[t - 1], three_k[t - 1]);
  ChildMasks masks{0U, 0U};
  for (int t = 0; t < 5; ++t) {
    const double new_k = sum - 2.0 * node.k[t];
    const double new_sum = 2.0 * sum - three_k[t];
    const bool reduced = three_k[t] < sum;             // l(w t) > l(w)
    const bool above = new_k < max_curvature;          // else the subtree is below every threshold
    const bool canonical = larger_after[t] < new_sum;  // t = max D_R(w t)
    masks.valid |= static_cast<unsigned>(reduced & above & canonical) << t;
    masks.counted |= static_cast<unsigned>(larger_before[t] < new_sum) << t;  // D_R(w t) = {t}
  }
  return masks;
}

// Visits the canonical children of `node` (whose masks are `masks`):
// on_child(child, new_k, counted) is called for each, and the walk descends
// into those that have children of their own, so leaves cost no call.
// Recursion depth is the word length, ~sqrt(K) at worst (parabolic points): a
// few hundred for any practical threshold.
template <class OnChild>
void walk_children(const Node& node, ChildMasks masks, const double* bounds, double max_curvature,
                   OnChild& on_child) {
  unsigned valid = masks.valid;
  while (valid != 0U) {
    const int t = std::countr_zero(valid);
    valid &= valid - 1U;
    Node child = node;
    const double new_k = node.sum - 2.0 * node.k[t];
    child.k[t] = new_k;
    child.sum = 2.0 * node.sum - 3.0 * node.k[t];
    while (new_k >= bounds[child.bin]) ++child.bin;
    const ChildMasks grandchildren = child_masks(child, max_curvature);
    if (on_child(child, new_k, ((masks.counted >> t) & 1U) != 0U) && grandchildren.valid != 0U) {
      walk_children(child, grandchildren, bounds, max_curvature, on_child);
    }
  }
}

template <class OnChild>
void walk_from(const Node& node, const double* bounds, double max_curvature, OnChild& on_child) {
  walk_children(node, child_masks(node, max_curvature), bounds, max_curvature, on_child);
}

struct Tally {
  std::vector<std::uint64_t> per_bin;
  std::uint64_t nodes = 0;
};

// Tallies into locals and adds to `tally` once: threads never write to shared
// cache lines inside the walk.
void walk_subtree(const Node& node, const Bounds& bounds, Tally& tally) {
  std::vector<std::uint64_t> per_bin(bounds.curvature.size(), 0);
  std::uint64_t nodes = 0;
  std::uint64_t* bins = per_bin.data();
  auto on_child = [bins, &nodes](const Node& child, double /*new_k*/, bool counted) {
    ++nodes;
    bins[child.bin] += counted ? 1U : 0U;
    return true;
  };
  walk_from(node, bounds.curvature.data(), bounds.max(), on_child);
  tally.nodes += nodes;
  for (std::size_t b = 0; b < per_bin.size(); ++b) tally.per_bin[b] += per_bin[b];
}

// Breadth-first to a frontier big enough to balance `threads` threads; the
// nodes above the frontier are tallied here.
std::vector<Node> expand_frontier(const Bounds& bounds, std::size_t wanted, Tally& tally) {
  std::vector<Node> frontier{root_node()};
  for (int level = 0; level < 64 && !frontier.empty() && frontier.size() < wanted; ++level) {
    std::vector<Node> next;
    for (const Node& node : frontier) {
      auto on_child = [&](const Node& child, double /*new_k*/, bool counted) {
        ++tally.nodes;
        tally.per_bin[static_cast<std::size_t>(child.bin)] += counted ? 1U : 0U;
        next.push_back(child);
        return false;  // one level only
      };
      walk_from(node, bounds.curvature.data(), bounds.max(), on_child);
    }
    frontier = std::move(next);
  }
  return frontier;
}

void check_radius(double radius, const std::string& key) {
  if (!(radius > 0.0 && radius < 1.0)) {
    throw InputError("argument", key, std::to_string(radius),
                     "a radius in (0, 1) in units of the initial unit spheres");
  }
}

}  // namespace

ApollonianCountResult count_apollonian_spheres(const ApollonianCountSettings& settings) {
  if (settings.min_radii.empty()) {
    throw InputError("argument", "min_radii", "(empty)", "at least one radius in (0, 1)");
  }
  for (double radius : settings.min_radii) check_radius(radius, "min_radii");
  std::vector<double> radii = settings.min_radii;
  std::sort(radii.begin(), radii.end(), std::greater<>());
  radii.erase(std::unique(radii.begin(), radii.end()), radii.end());

  Bounds bounds;
  for (double radius : radii) bounds.curvature.push_back(1.0 / radius);

  const int threads = settings.threads > 0 ? settings.threads : omp_get_max_threads();
  const auto start = std::chrono::steady_clock::now();

  Tally total;
  total.per_bin.assign(radii.size(), 0);
  const std::vector<Node> frontier =
      expand_frontier(bounds, static_cast<std::size_t>(threads) * 512U, total);

  std::vector<Tally> per_thread(static_cast<std::size_t>(threads));
  for (Tally& tally : per_thread) tally.per_bin.assign(radii.size(), 0);
  const auto tasks = static_cast<std::ptrdiff_t>(frontier.size());
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (std::ptrdiff_t i = 0; i < tasks; ++i) {
    walk_subtree(frontier[static_cast<std::size_t>(i)], bounds,
                 per_thread[static_cast<std::size_t>(omp_get_thread_num())]);
  }
  for (const Tally& tally : per_thread) {  // integer sums: order-independent
    total.nodes += tally.nodes;
    for (std::size_t b = 0; b < radii.size(); ++b) total.per_bin[b] += tally.per_bin[b];
  }

  ApollonianCountResult result;
  result.threads = threads;
  result.configurations = total.nodes;
  std::uint64_t cumulative = 4;  // the unit spheres, radius 1 > every r_min
  for (std::size_t b = 0; b < radii.size(); ++b) {
    cumulative += total.per_bin[b];
    result.counts.push_back({radii[b], cumulative});
  }
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

std::uint64_t count_apollonian_spheres(double min_radius, int threads) {
  ApollonianCountSettings settings;
  settings.min_radii = {min_radius};
  settings.threads = threads;
  return count_apollonian_spheres(settings).counts.front().count;
}

void for_each_apollonian_curvature(double min_radius,
                                   const std::function<void(double curvature)>& visit) {
  check_radius(min_radius, "min_radius");
  const Bounds bounds{{1.0 / min_radius}};
  auto on_child = [&visit](const Node& /*child*/, double new_k, bool counted) {
    if (counted) visit(new_k);
    return true;
  };
  walk_from(root_node(), bounds.curvature.data(), bounds.max(), on_child);
}

std::uint64_t count_pruning_invariant_violations(double min_radius) {
  check_radius(min_radius, "min_radius");
  const double max_curvature = 1.0 / min_radius;
  std::uint64_t violations = 0;
  // Every element of W on the canonical tree whose largest curvature is below
  // 1/min_radius, plus the children the counting walk prunes.
  std::function<void(const Node&)> visit = [&](const Node& node) {
    const double node_max = *std::max_element(node.k.begin(), node.k.end());
    for (int t = 0; t < 5; ++t) {
      const double delta = node.sum - 3.0 * node.k[t];  // k_t' - k_t
      if (delta < 0.0) {
        if (delta > -0.55) ++violations;  // descent margin
        continue;
      }
      if (delta < 0.55) ++violations;  // reduced step: curvature grows by >= 0.55
      const double new_k = node.sum - 2.0 * node.k[t];
      const double new_sum = 2.0 * node.sum - 3.0 * node.k[t];
      bool canonical = true;
      for (int s = t + 1; s < 5; ++s) canonical = canonical && 3.0 * node.k[s] < new_sum;
      if (!canonical) continue;
      bool counted = true;
      for (int s = 0; s < t; ++s) counted = counted && 3.0 * node.k[s] < new_sum;
      Node child = node;
      child.k[t] = new_k;
      child.sum = new_sum;
      // A counted sphere is the largest curvature of its configuration, so it is
      // no larger than any sphere on its path: pruning at the newest is safe.
      if (counted && !(new_k > node_max)) ++violations;
      if (std::max(node_max, new_k) < max_curvature) visit(child);
    }
  };
  visit(root_node());
  return violations;
}

std::vector<double> log_spaced_radii(double largest, double smallest, int per_decade) {
  check_radius(largest, "largest");
  check_radius(smallest, "smallest");
  if (per_decade < 1) {
    throw InputError("argument", "per_decade", std::to_string(per_decade), "an integer >= 1");
  }
  std::vector<double> radii;
  for (int j = 0;; ++j) {
    const double radius = largest * std::pow(10.0, -static_cast<double>(j) / per_decade);
    if (radius < smallest * (1.0 - 1e-12)) break;
    radii.push_back(radius);
  }
  if (radii.back() > smallest * (1.0 + 1e-12)) radii.push_back(smallest);
  return radii;
}

namespace {

// Least-squares slope of ln N against ln r_min over counts[first..last], as D
// (= minus the slope).
double fitted_dimension(const std::vector<ThresholdCount>& counts, std::size_t first,
                        std::size_t last) {
  double mean_x = 0;
  double mean_y = 0;
  const auto n = static_cast<double>(last - first + 1);
  for (std::size_t i = first; i <= last; ++i) {
    mean_x += std::log(counts[i].min_radius) / n;
    mean_y += std::log(static_cast<double>(counts[i].count)) / n;
  }
  double sxy = 0;
  double sxx = 0;
  for (std::size_t i = first; i <= last; ++i) {
    const double dx = std::log(counts[i].min_radius) - mean_x;
    sxy += dx * (std::log(static_cast<double>(counts[i].count)) - mean_y);
    sxx += dx * dx;
  }
  return -sxy / sxx;
}

double local_dimension(const ThresholdCount& large, const ThresholdCount& small) {
  return -(std::log(static_cast<double>(small.count)) -
           std::log(static_cast<double>(large.count))) /
         (std::log(small.min_radius) - std::log(large.min_radius));
}

}  // namespace

DimensionEstimate estimate_fractal_dimension(const std::vector<ThresholdCount>& counts,
                                             double fit_decades) {
  std::vector<ThresholdCount> sorted = counts;
  std::sort(sorted.begin(), sorted.end(), [](const ThresholdCount& a, const ThresholdCount& b) {
    return a.min_radius > b.min_radius;
  });
  if (!(fit_decades >= 0.5)) {
    throw InputError("argument", "fit_decades", std::to_string(fit_decades), "a number >= 0.5");
  }
  const auto decades = [](double large, double small) { return std::log10(large / small); };
  if (sorted.size() < 4 || decades(sorted.front().min_radius, sorted.back().min_radius) <
                               std::max(2.0, fit_decades) - 1e-9) {
    throw InputError("argument", "counts", std::to_string(sorted.size()) + " thresholds",
                     "thresholds spanning at least max(2, fit_decades) decades");
  }
  for (const ThresholdCount& c : sorted) {
    if (c.count == 0 || !(c.min_radius > 0)) {
      throw InputError("argument", "counts", "a zero count or radius", "positive counts and radii");
    }
  }

  DimensionEstimate estimate;
  const std::size_t last = sorted.size() - 1;
  const double smallest = sorted[last].min_radius;
  std::size_t first = last;
  while (first > 0 && decades(sorted[first - 1].min_radius, smallest) <= fit_decades + 1e-9) {
    --first;
  }
  std::size_t middle = last;
  while (middle > first &&
         decades(sorted[middle - 1].min_radius, smallest) <= 0.5 * fit_decades + 1e-9) {
    --middle;
  }
  estimate.fit_largest_radius = sorted[first].min_radius;
  estimate.fit_smallest_radius = smallest;
  estimate.dimension = fitted_dimension(sorted, first, last);
  estimate.half_range_dimension =
      last - middle >= 1 ? fitted_dimension(sorted, middle, last) : estimate.dimension;

  // One-decade slopes: each threshold with the one nearest a decade smaller.
  for (std::size_t i = 0; i < sorted.size(); ++i) {
    std::size_t best = sorted.size();
    double best_error = 0.05;  // accept 10^(1 +- 0.05)
    for (std::size_t j = i + 1; j < sorted.size(); ++j) {
      const double error = std::abs(decades(sorted[i].min_radius, sorted[j].min_radius) - 1.0);
      if (error < best_error) {
        best_error = error;
        best = j;
      }
    }
    if (best < sorted.size()) {
      estimate.decade_slopes.push_back({sorted[i].min_radius, sorted[best].min_radius,
                                        local_dimension(sorted[i], sorted[best])});
    }
  }
  // The spread is taken over the one-decade windows lying wholly inside the fit
  // range; with fewer than three of those (a fit range of about one decade),
  // over the windows that end inside it.
  std::vector<double> in_range;
  std::vector<double> ending_in_range;
  for (const LocalSlope& slope : estimate.decade_slopes) {
    if (slope.min_radius_small < smallest * (1 - 1e-12)) continue;
    if (slope.min_radius_small <= estimate.fit_largest_radius * (1 + 1e-12)) {
      ending_in_range.push_back(slope.dimension);
    }
    if (slope.min_radius_large <= estimate.fit_largest_radius * (1 + 1e-12)) {
      in_range.push_back(slope.dimension);
    }
  }
  if (in_range.size() < 3) in_range = ending_in_range;
  double mean = 0;
  for (double d : in_range) mean += d / static_cast<double>(in_range.size());
  double variance = 0;
  for (double d : in_range) variance += (d - mean) * (d - mean);
  estimate.slope_spread =
      in_range.size() > 1 ? std::sqrt(variance / static_cast<double>(in_range.size() - 1)) : 0.0;
  const double last_decade =
      estimate.decade_slopes.empty() ? estimate.dimension : estimate.decade_slopes.back().dimension;
  estimate.uncertainty =
      std::max({std::abs(estimate.half_range_dimension - estimate.dimension), estimate.slope_spread,
                std::abs(last_decade - estimate.dimension)});
  return estimate;
}

}  // namespace crushdem::packing
