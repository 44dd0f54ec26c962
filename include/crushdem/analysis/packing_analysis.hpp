#pragma once
// The paper's packing quantities, one definition each (DESIGN.md section 4).
//
// Everything here works on a plain particle set: an equivalent diameter d_e [m]
// and a solid volume [m^3] per particle (exact clump volume for clumps), a list of
// particle-particle contact points (a pair may appear more than once when two
// clumps touch at several points; wall / membrane / enclosing-sphere contacts are
// NOT particle contacts and must not be listed), and a container volume V_T [m^3].
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace crushdem::analysis {

struct ParticleSet {
  std::vector<double> diameter;  // equivalent diameter d_e [m] (any consistent length unit)
  std::vector<double> volume;    // solid volume [m^3] (same unit cubed)
  [[nodiscard]] std::size_t size() const { return diameter.size(); }
};

// One contact point between particles i and j (indices into ParticleSet), i != j.
using ContactPair = std::pair<std::uint32_t, std::uint32_t>;

struct Volumetrics {
  double v_solid = 0;      // V_S: sum of particle volumes
  double v_total = 0;      // V_T: container volume
  double v_voids = 0;      // V_V = V_T - V_S
  double voids_ratio = 0;  // e = V_V / V_S
  double porosity = 0;     // n = V_V / V_T
};
Volumetrics volumetrics(const ParticleSet& particles, double v_total);

// Coordination per particle: contact points, and distinct neighbours.
struct Coordination {
  std::vector<std::uint32_t> contact_points;
  std::vector<std::uint32_t> distinct_neighbours;
  double mean_contact_points = 0;  // 2 * contacts / particles
  double mean_distinct_neighbours = 0;
};
Coordination coordination(std::size_t particle_count, const std::vector<ContactPair>& contacts);

// Z_sm / Z_bg classification. Neighbours whose diameters agree within the
// relative tolerance count as neither smaller nor bigger. A particle is a
// "smallest particle" iff Z_sm <= Z_bg (a rattler with no contacts is one).
struct SmallestParticles {
  std::vector<std::uint32_t> z_smaller;  // contacts with smaller neighbours
  std::vector<std::uint32_t> z_bigger;   // contacts with bigger neighbours
  std::vector<bool> is_smallest;
  std::size_t count = 0;  // number of smallest particles
  double v_sm = 0;        // their total volume
  double v_sm_star = 0;   // v_sm / V_S
};
SmallestParticles smallest_particles(const ParticleSet& particles,
                                     const std::vector<ContactPair>& contacts,
                                     double equal_size_tolerance = 1e-9);

// Earlier criteria, for comparison: particles with at most `max_contacts`
// contact points (the paper's Z <= 5 for spheres), and the physically smallest
// size class (diameter within the relative tolerance of the minimum).
struct CriterionVolume {
  std::size_t count = 0;
  double volume = 0;
  double volume_star = 0;  // volume / V_S
};
CriterionVolume low_coordination_particles(const ParticleSet& particles,
                                           const std::vector<ContactPair>& contacts,
                                           std::uint32_t max_contacts = 5);
CriterionVolume physically_smallest_class(const ParticleSet& particles,
                                          double equal_size_tolerance = 1e-9);

// Particle size distribution, one row per distinct diameter (ascending).
struct PsdRow {
  double diameter = 0;
  std::size_t count = 0;          // particles of this size (within tolerance)
  double percent_finer = 0;       // % of total mass with d_e <= diameter
  std::size_t number_larger = 0;  // N(L > diameter)
};
std::vector<PsdRow> particle_size_distribution(const ParticleSet& particles,
                                               double equal_size_tolerance = 1e-9);
std::size_t distinct_sizes(const ParticleSet& particles, double equal_size_tolerance = 1e-9);

// Straight-line fit y = a + b x by least squares, with R^2 and the standard
// error of the slope.
struct LineFit {
  double intercept = 0;
  double slope = 0;
  double r2 = 0;
  double slope_stderr = 0;
  std::size_t points = 0;
};
LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y);

// Through-origin fit y = c x, with R^2 = 1 - SS_res / SS_tot (SS_tot about the mean of y).
struct OriginFit {
  double slope = 0;
  double r2 = 0;
  std::size_t points = 0;
};
OriginFit fit_through_origin(const std::vector<double>& x, const std::vector<double>& y);

// Fractal dimension D from log N(L > d) = a - D log d over [d_lo, d_hi]
// (sampled at the distinct sizes in range). If d_lo/d_hi are <= 0 the range is
// chosen automatically (documented in docs/analysis.md). The range, its span in
// decades and the fit quality are always reported.
//
// Sizes whose N(L > d) is 0 (the largest size) have no logarithm and are never
// fitted. With fewer than 2 points the fit is undefined: dimension, r2 and
// dimension_stderr are NaN and points says how many there were.
struct FractalFit {
  double dimension = 0;  // D
  double dimension_stderr = 0;
  double r2 = 0;
  double d_lo = 0;          // smallest size actually fitted [length]
  double d_hi = 0;          // largest size actually fitted [length]
  double decades = 0;       // log10(d_hi / d_lo)
  double bend_decades = 0;  // |c| of the straightness test below, over the fitted range
  std::size_t points = 0;
  bool d_lo_automatic = false;  // d_lo chosen by the rule below, not given
  bool d_hi_automatic = false;  // d_hi chosen by the rule below, not given
};

// The automatic range rule (docs/analysis.md, "Fractal range"):
//  - d_hi: the largest distinct size with N(L > d) >= min_number_larger, so the
//    coarse end is not a fit to counts of a handful of particles;
//  - d_lo: a fractal distribution is a straight line in log N against log d,
//    and an incomplete fine tail bends it down. Candidates d_lo = d_hi 10^(-k s)
//    (s = step_decades, k s >= min_decades, down to the finest size) are tested
//    by fitting a parabola y = a + b u + c u^2 to log10 N over the range, with
//    u = (log10 d - centre) / half-width in [-1, 1]; |c| is how far, in decades
//    of N, the data bend away from a straight line across the range. d_lo is
//    the smallest candidate with |c| <= max_bend_decades (and >= 3 points).
//    If none passes, the least bent candidate is used (bend_decades reports it).
struct FractalRangeRule {
  std::size_t min_number_larger = 10;
  double step_decades = 0.1;
  double min_decades = 0.3;
  double max_bend_decades = 0.05;
};

FractalFit fit_fractal_dimension(const ParticleSet& particles, double d_lo = 0, double d_hi = 0,
                                 double equal_size_tolerance = 1e-9);
// Same, from an already computed distribution (avoids sorting twice).
FractalFit fit_fractal_dimension(const std::vector<PsdRow>& psd, double d_lo, double d_hi,
                                 const FractalRangeRule& rule = {});

// True iff a and b agree within the relative tolerance:
// |a - b| <= tolerance * max(|a|, |b|). The equality used by Z_sm / Z_bg.
[[nodiscard]] bool same_size(double a, double b, double equal_size_tolerance);

// Checks that every contact names two different particles below
// particle_count; throws std::invalid_argument naming the first bad contact
// (a programmer error: readers of user files validate before calling).
void check_contacts(std::size_t particle_count, const std::vector<ContactPair>& contacts);

}  // namespace crushdem::analysis
