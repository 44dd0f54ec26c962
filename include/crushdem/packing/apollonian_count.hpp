#pragma once
// Streaming counts of size-threshold 3D Apollonian packings, and the fractal
// dimension from them. No sphere is stored: the walk carries five curvatures.
//
// Why the naive reflection tree overcounts. The Descartes reflections S_i
// (slot i := sum of the other four - itself, descartes.hpp) satisfy S_i^2 = 1
// and (S_i S_j)^3 = 1, so S_i S_j S_i and S_j S_i S_j reach the same sphere and a
// tree that only forbids undoing the last letter counts it twice.
//
// The Coxeter argument. In the basis of the five initial spheres the matrices
// S_i are exactly the Tits geometric representation of the Coxeter group W with
// five generators and m_ij = 3 (s_i(alpha_j) = alpha_j + alpha_i, s_i(alpha_i) =
// -alpha_i), which is faithful. The curvature vector after the word w is
// kappa(w) = w^-1 kappa_0, and reflecting slot t changes kappa_t by
//     Delta = sum(kappa) - 3 kappa_t = -2 B(w alpha_t, kappa_0),
// B the Tits form. B(alpha_i, kappa_0) < 0 for every simple root (-sqrt6 for
// the enclosing slot, (sqrt6 - 3)/2 for the unit spheres), so Delta > 0 exactly
// when w alpha_t is a positive root, i.e. when l(w t) > l(w), and |Delta| >= 0.55
// always. Hence the right descent set is read off the curvatures:
//     D_R(w) = { s : 3 kappa_s(w) > sum(kappa(w)) },
// with a margin of 0.55 that floating point cannot cross. The sphere in slot s
// is fixed by the other four reflections, so a sphere is a pair (s, coset
// w W_{S\{s}}); distinct cosets are distinct spheres (stabilisers of points of
// the closed fundamental chamber are the standard parabolics, and the augmented
// curvature-centre map of Lagarias-Mallows-Wilks is invertible). The spheres
// outside the initial configuration are therefore in one-to-one correspondence
// with the elements whose right descent set is exactly {s}, the sphere being
// the one just placed in slot s.
//
// The walk. Every element of W is visited once on the canonical spanning tree
// parent(w) = w * max D_R(w): the child w t of w exists iff l(w t) > l(w) and t
// is the largest descent of w t. A sphere is counted at the children whose
// descent set is {t}. Pruning: along a reduced word every curvature only grows
// (Delta > 0), and a counted sphere is the largest curvature of its
// configuration (it alone exceeds sum/3). So every sphere counted below a node
// is at least as curved as the largest curvature on the path to it, and a child
// whose new sphere is below the threshold is pruned with its subtree - exactly,
// not heuristically (the tests also check it against a storing enumerator). See
// docs/apollonian-count.md.
//
// Lengths are in units of the initial unit spheres (radius 1); the enclosing
// sphere (radius 1 + sqrt(3/2)) is the container and is never counted, the four
// unit spheres are.
#include <cstdint>
#include <functional>
#include <vector>

namespace crushdem::packing {

struct ApollonianCountSettings {
  // Radii r_min [unit-sphere radii] at which N(r > r_min) is wanted, in any
  // order; each in (0, 1). The walk is pruned at the smallest.
  std::vector<double> min_radii;
  // OpenMP threads for the walk; 0 = the OpenMP default. Counts do not depend
  // on it (integer sums).
  int threads = 0;
};

struct ThresholdCount {
  double min_radius = 0;    // r_min [unit-sphere radii]
  std::uint64_t count = 0;  // spheres with radius > r_min (enclosing sphere excluded)
};

struct ApollonianCountResult {
  std::vector<ThresholdCount> counts;  // by decreasing min_radius
  std::uint64_t configurations = 0;    // tree nodes visited (elements of W), root excluded
  double seconds = 0;                  // wall time of the walk [s]
  int threads = 1;                     // threads actually used
};

// Counts the spheres of the threshold packings; throws InputError on radii
// outside (0, 1) or an empty list.
[[nodiscard]] ApollonianCountResult count_apollonian_spheres(
    const ApollonianCountSettings& settings);

// Number of spheres with radius > min_radius (single threshold convenience).
[[nodiscard]] std::uint64_t count_apollonian_spheres(double min_radius, int threads = 0);

// Calls visit(curvature) for every counted sphere with radius > min_radius
// other than the four unit spheres, in the (deterministic, single-threaded)
// walk order. For tests and small counts.
void for_each_apollonian_curvature(double min_radius,
                                   const std::function<void(double curvature)>& visit);

// Walks every element of W whose configuration has all radii > min_radius (and
// the children the counting walk prunes) and checks the invariants the walk
// relies on: descents and ascents are separated by |Delta| >= 0.55, and a
// counted sphere has a larger curvature than every sphere of its parent's
// configuration. Returns the number of violations (0 expected).
// Single-threaded; for tests.
[[nodiscard]] std::uint64_t count_pruning_invariant_violations(double min_radius);

// Thresholds log-spaced from `largest` down to `smallest` (both included when
// `smallest` is on the grid 10^(-j/per_decade) * largest; otherwise the grid
// stops at the last point >= smallest and `smallest` is appended).
[[nodiscard]] std::vector<double> log_spaced_radii(double largest, double smallest, int per_decade);

// Fractal dimension from N(r > r_min) ~ C r_min^-D.
struct LocalSlope {
  double min_radius_large = 0;  // the pair of thresholds the slope spans
  double min_radius_small = 0;
  double dimension = 0;  // -d ln N / d ln r_min over that pair
};

struct DimensionEstimate {
  double dimension = 0;           // least-squares slope over the fit range
  double uncertainty = 0;         // see estimate_fractal_dimension
  double fit_largest_radius = 0;  // fit range [r_min]
  double fit_smallest_radius = 0;
  double half_range_dimension = 0;        // fit over the smaller-r half of the fit range
  double slope_spread = 0;                // sample std of the one-decade slopes used
  std::vector<LocalSlope> decade_slopes;  // slope over one decade, every threshold
};

// Fits ln N against ln r_min over the last `fit_decades` decades of the counts
// (the asymptotic end). The uncertainty is the largest of: the change of the
// fit when only the smaller-r half of the range is used (drift from
// corrections to scaling), the spread (sample standard deviation) of the
// one-decade slopes inside the range (windows wholly inside when there are at
// least three, else the windows ending inside it), and the difference between
// the last one-decade slope and the fit. It is a systematic, deliberately
// conservative estimate, not a statistical error bar: the counts are exact and
// the scatter comes from the discrete size spectrum (sizes come in orbits of up
// to 24 equal spheres). Needs thresholds spanning at least max(2, fit_decades)
// decades; throws InputError otherwise.
[[nodiscard]] DimensionEstimate estimate_fractal_dimension(
    const std::vector<ThresholdCount>& counts, double fit_decades = 2.0);

}  // namespace crushdem::packing
