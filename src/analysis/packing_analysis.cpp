// The paper's packing quantities (DESIGN.md section 4; de Bono & McDowell,
// section 4.2). Every function is O(N log N) in particles plus O(M log M) in
// contact points at most: the Apollonian packing after 9 iterations has 473,039
// spheres and about 2.5 million contacts, so nothing here may look at all pairs.
//
// Size classes. Diameters come from floating-point geometry (Descartes
// reflections, clump volumes), so "the same size" means equal within a
// relative tolerance. Two places use it:
//  - pairwise, for Z_sm / Z_bg: a neighbour is smaller iff d_j < d_i and not
//    same_size(d_i, d_j);
//  - for size classes (PSD, distinct sizes, physically smallest class): sort,
//    then group consecutive values whose relative difference to the group's
//    FIRST (smallest) value is <= tolerance. Anchoring at the first value keeps
//    a chain of near-equal values from drifting into one huge class.
#include "crushdem/analysis/packing_analysis.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace crushdem::analysis {

namespace {

constexpr double not_a_number = std::numeric_limits<double>::quiet_NaN();

// Division that reports an undefined ratio (empty set, zero volume) as NaN
// rather than inf or a silent 0; JSON writers turn NaN into null.
double ratio(double numerator, double denominator) {
  return denominator != 0 ? numerator / denominator : not_a_number;
}

double total_volume(const ParticleSet& particles) {
  // Summed in index order so the result is reproducible bit for bit.
  return std::accumulate(particles.volume.begin(), particles.volume.end(), 0.0);
}

void check_particle_set(const ParticleSet& particles) {
  if (particles.volume.size() != particles.diameter.size()) {
    throw std::invalid_argument("ParticleSet: " + std::to_string(particles.diameter.size()) +
                                " diameters but " + std::to_string(particles.volume.size()) +
                                " volumes");
  }
}

// One size class: rows [begin, end) of `order` (indices sorted by diameter).
struct SizeClass {
  std::size_t begin = 0;
  std::size_t end = 0;
};

std::vector<std::uint32_t> indices_by_diameter(const ParticleSet& particles) {
  std::vector<std::uint32_t> order(particles.size());
  std::iota(order.begin(), order.end(), 0U);
  // Ties broken by index so the order (and every sum over it) is deterministic.
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    const double da = particles.diameter[a];
    const double db = particles.diameter[b];
    return da < db || (da == db && a < b);
  });
  return order;
}

std::vector<SizeClass> size_classes(const ParticleSet& particles,
                                    const std::vector<std::uint32_t>& order,
                                    double equal_size_tolerance) {
  std::vector<SizeClass> classes;
  std::size_t begin = 0;
  while (begin < order.size()) {
    const double first = particles.diameter[order[begin]];
    std::size_t end = begin + 1;
    while (end < order.size() &&
           particles.diameter[order[end]] - first <= equal_size_tolerance * std::abs(first)) {
      ++end;
    }
    classes.push_back({begin, end});
    begin = end;
  }
  return classes;
}

// Straightness test of log10 N(L > d) against log10 d over [lower, upper]:
// least-squares parabola y = a + b u + c u^2 with u scaled to [-1, 1] over the
// range, so |c| is the bend away from a straight line in decades of N.
struct RangeBend {
  double bend_decades = 0;
  std::size_t points = 0;
};

RangeBend bend_over_range(const std::vector<PsdRow>& psd, double lower, double upper) {
  const double centre = 0.5 * (std::log10(lower) + std::log10(upper));
  const double half_width = 0.5 * (std::log10(upper) - std::log10(lower));
  // Normal equations: sum u^(i+j) * coef_j = sum y u^i.
  std::array<double, 5> s{};
  std::array<double, 3> t{};
  RangeBend result;
  for (const PsdRow& row : psd) {
    if (row.diameter < lower || row.diameter > upper || row.number_larger == 0) {
      continue;
    }
    const double u = (std::log10(row.diameter) - centre) / half_width;
    const double y = std::log10(static_cast<double>(row.number_larger));
    double power = 1;
    for (std::size_t i = 0; i < s.size(); ++i) {
      s[i] += power;
      if (i < t.size()) {
        t[i] += y * power;
      }
      power *= u;
    }
    ++result.points;
  }
  if (result.points < 3) {
    result.bend_decades = not_a_number;
    return result;
  }
  // Cramer's rule for the 3 x 3 symmetric system; only c (the u^2 term) is needed.
  using Matrix3 = std::array<std::array<double, 3>, 3>;
  const Matrix3 m = {{{s[0], s[1], s[2]}, {s[1], s[2], s[3]}, {s[2], s[3], s[4]}}};
  auto det3 = [](const Matrix3& a) {
    return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
           a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
           a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
  };
  const double det = det3(m);
  if (!(std::abs(det) > 0)) {  // all points at (nearly) one or two abscissae
    result.bend_decades = not_a_number;
    return result;
  }
  const Matrix3 mc = {{{s[0], s[1], t[0]}, {s[1], s[2], t[1]}, {s[2], s[3], t[2]}}};
  result.bend_decades = std::abs(det3(mc) / det);
  return result;
}

}  // namespace

bool same_size(double a, double b, double equal_size_tolerance) {
  return std::abs(a - b) <= equal_size_tolerance * std::max(std::abs(a), std::abs(b));
}

void check_contacts(std::size_t particle_count, const std::vector<ContactPair>& contacts) {
  for (std::size_t c = 0; c < contacts.size(); ++c) {
    const auto [i, j] = contacts[c];
    if (i >= particle_count || j >= particle_count || i == j) {
      throw std::invalid_argument(
          "contact " + std::to_string(c) + " = (" + std::to_string(i) + ", " + std::to_string(j) +
          ") must join two different particles below " + std::to_string(particle_count));
    }
  }
}

Volumetrics volumetrics(const ParticleSet& particles, double v_total) {
  check_particle_set(particles);
  Volumetrics result;
  result.v_solid = total_volume(particles);
  result.v_total = v_total;
  result.v_voids = v_total - result.v_solid;
  result.voids_ratio = ratio(result.v_voids, result.v_solid);
  result.porosity = ratio(result.v_voids, v_total);
  return result;
}

Coordination coordination(std::size_t particle_count, const std::vector<ContactPair>& contacts) {
  check_contacts(particle_count, contacts);
  Coordination result;
  result.contact_points.assign(particle_count, 0);
  result.distinct_neighbours.assign(particle_count, 0);
  for (const auto& [i, j] : contacts) {
    ++result.contact_points[i];
    ++result.contact_points[j];
  }
  // Distinct neighbours: a pair listed k times (k contact points between two
  // clumps) is one neighbour. Sort the unordered pairs and count each once.
  std::vector<ContactPair> pairs(contacts.size());
  std::transform(contacts.begin(), contacts.end(), pairs.begin(), [](const ContactPair& c) {
    return c.first < c.second ? c : ContactPair{c.second, c.first};
  });
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  for (const auto& [i, j] : pairs) {
    ++result.distinct_neighbours[i];
    ++result.distinct_neighbours[j];
  }
  const auto n = static_cast<double>(particle_count);
  result.mean_contact_points = ratio(2.0 * static_cast<double>(contacts.size()), n);
  result.mean_distinct_neighbours = ratio(2.0 * static_cast<double>(pairs.size()), n);
  return result;
}

SmallestParticles smallest_particles(const ParticleSet& particles,
                                     const std::vector<ContactPair>& contacts,
                                     double equal_size_tolerance) {
  check_particle_set(particles);
  check_contacts(particles.size(), contacts);
  SmallestParticles result;
  result.z_smaller.assign(particles.size(), 0);
  result.z_bigger.assign(particles.size(), 0);
  // Every listed contact point counts (the paper counts contacts, and a clump
  // pair may touch at several points). Equal sizes count in neither Z.
  for (const auto& [i, j] : contacts) {
    const double di = particles.diameter[i];
    const double dj = particles.diameter[j];
    if (same_size(di, dj, equal_size_tolerance)) {
      continue;
    }
    const auto [small, big] = di < dj ? std::pair{i, j} : std::pair{j, i};
    ++result.z_bigger[small];
    ++result.z_smaller[big];
  }
  result.is_smallest.assign(particles.size(), false);
  for (std::size_t p = 0; p < particles.size(); ++p) {
    // Z_sm <= Z_bg: a rattler (0 <= 0) and a particle among equals are smallest.
    if (result.z_smaller[p] <= result.z_bigger[p]) {
      result.is_smallest[p] = true;
      ++result.count;
      result.v_sm += particles.volume[p];
    }
  }
  result.v_sm_star = ratio(result.v_sm, total_volume(particles));
  return result;
}

CriterionVolume low_coordination_particles(const ParticleSet& particles,
                                           const std::vector<ContactPair>& contacts,
                                           std::uint32_t max_contacts) {
  check_particle_set(particles);
  const Coordination z = coordination(particles.size(), contacts);
  CriterionVolume result;
  for (std::size_t p = 0; p < particles.size(); ++p) {
    if (z.contact_points[p] <= max_contacts) {
      ++result.count;
      result.volume += particles.volume[p];
    }
  }
  result.volume_star = ratio(result.volume, total_volume(particles));
  return result;
}

CriterionVolume physically_smallest_class(const ParticleSet& particles,
                                          double equal_size_tolerance) {
  check_particle_set(particles);
  CriterionVolume result;
  if (particles.size() == 0) {
    result.volume_star = not_a_number;
    return result;
  }
  const auto order = indices_by_diameter(particles);
  const auto classes = size_classes(particles, order, equal_size_tolerance);
  for (std::size_t k = classes.front().begin; k < classes.front().end; ++k) {
    ++result.count;
    result.volume += particles.volume[order[k]];
  }
  result.volume_star = ratio(result.volume, total_volume(particles));
  return result;
}

std::vector<PsdRow> particle_size_distribution(const ParticleSet& particles,
                                               double equal_size_tolerance) {
  check_particle_set(particles);
  const auto order = indices_by_diameter(particles);
  const auto classes = size_classes(particles, order, equal_size_tolerance);
  // Percent finer by mass: with one solid density, mass fractions equal
  // volume fractions, so volumes are summed (docs/analysis.md).
  const double v_solid = total_volume(particles);
  std::vector<PsdRow> rows;
  rows.reserve(classes.size());
  double volume_finer = 0;
  std::size_t count_finer = 0;
  for (const SizeClass& c : classes) {
    PsdRow row;
    // The class is labelled by its first (smallest) member, the anchor of the
    // grouping rule; members differ from it by at most the tolerance.
    row.diameter = particles.diameter[order[c.begin]];
    row.count = c.end - c.begin;
    for (std::size_t k = c.begin; k < c.end; ++k) {
      volume_finer += particles.volume[order[k]];
    }
    count_finer += row.count;
    row.percent_finer = 100.0 * ratio(volume_finer, v_solid);
    row.number_larger = particles.size() - count_finer;
    rows.push_back(row);
  }
  if (!rows.empty()) {
    rows.back().percent_finer = 100.0;  // exactly, whatever the rounding of the sums
  }
  return rows;
}

std::size_t distinct_sizes(const ParticleSet& particles, double equal_size_tolerance) {
  check_particle_set(particles);
  const auto order = indices_by_diameter(particles);
  return size_classes(particles, order, equal_size_tolerance).size();
}

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size()) {
    throw std::invalid_argument("fit_line: x and y differ in length");
  }
  LineFit fit;
  fit.points = x.size();
  const auto n = static_cast<double>(x.size());
  if (x.size() < 2) {
    fit.intercept = fit.slope = fit.r2 = fit.slope_stderr = not_a_number;
    return fit;
  }
  // Centred sums (two passes) to avoid the cancellation of sum(x^2) - n mean^2.
  const double mean_x = std::accumulate(x.begin(), x.end(), 0.0) / n;
  const double mean_y = std::accumulate(y.begin(), y.end(), 0.0) / n;
  double sxx = 0;
  double sxy = 0;
  double syy = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    const double dx = x[k] - mean_x;
    const double dy = y[k] - mean_y;
    sxx += dx * dx;
    sxy += dx * dy;
    syy += dy * dy;
  }
  if (sxx == 0) {  // all x equal: no slope
    fit.intercept = fit.slope = fit.r2 = fit.slope_stderr = not_a_number;
    return fit;
  }
  fit.slope = sxy / sxx;
  fit.intercept = mean_y - fit.slope * mean_x;
  double ss_res = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    const double r = y[k] - (fit.intercept + fit.slope * x[k]);
    ss_res += r * r;
  }
  fit.r2 = syy > 0 ? 1.0 - ss_res / syy : (ss_res == 0 ? 1.0 : not_a_number);
  // Standard error of the slope: sqrt(s^2 / Sxx), s^2 = SS_res / (n - 2).
  fit.slope_stderr = x.size() > 2 ? std::sqrt(ss_res / (n - 2.0) / sxx) : not_a_number;
  return fit;
}

OriginFit fit_through_origin(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size()) {
    throw std::invalid_argument("fit_through_origin: x and y differ in length");
  }
  OriginFit fit;
  fit.points = x.size();
  double sxx = 0;
  double sxy = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    sxx += x[k] * x[k];
    sxy += x[k] * y[k];
  }
  if (x.empty() || sxx == 0) {
    fit.slope = fit.r2 = not_a_number;
    return fit;
  }
  // Least squares for y = c x: c = sum(x y) / sum(x^2).
  fit.slope = sxy / sxx;
  const double mean_y = std::accumulate(y.begin(), y.end(), 0.0) / static_cast<double>(y.size());
  double ss_res = 0;
  double ss_tot = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    const double r = y[k] - fit.slope * x[k];
    ss_res += r * r;
    ss_tot += (y[k] - mean_y) * (y[k] - mean_y);
  }
  // R^2 about the mean of y, as requested (it can be negative when a line
  // forced through the origin fits worse than the mean).
  fit.r2 = ss_tot > 0 ? 1.0 - ss_res / ss_tot : (ss_res == 0 ? 1.0 : not_a_number);
  return fit;
}

FractalFit fit_fractal_dimension(const std::vector<PsdRow>& psd, double d_lo, double d_hi,
                                 const FractalRangeRule& rule) {
  FractalFit fit;
  fit.d_hi_automatic = !(d_hi > 0);
  fit.d_lo_automatic = !(d_lo > 0);

  // Coarse end: the largest size whose N(L > d) is well counted.
  double upper = d_hi;
  if (fit.d_hi_automatic) {
    upper = -1;
    for (auto row = psd.rbegin(); row != psd.rend(); ++row) {
      if (row->number_larger >= std::max<std::size_t>(rule.min_number_larger, 1)) {
        upper = row->diameter;
        break;
      }
    }
  }

  // Fine end: the smallest candidate over which log N(L > d) is still straight
  // (see the header and docs/analysis.md).
  double lower = d_lo;
  if (fit.d_lo_automatic) {
    lower = upper;  // if nothing qualifies the range collapses to one point
    if (upper > 0 && rule.step_decades > 0 && !psd.empty()) {
      const double finest = psd.front().diameter;
      const int first_step =
          std::max(1, static_cast<int>(std::ceil(rule.min_decades / rule.step_decades - 1e-9)));
      bool passed = false;
      double least_bend = std::numeric_limits<double>::infinity();
      for (int k = first_step;; ++k) {
        const double candidate = upper * std::pow(10.0, -rule.step_decades * k);
        const RangeBend test = bend_over_range(psd, candidate, upper);
        if (test.points >= 3 && test.bend_decades <= rule.max_bend_decades) {
          lower = candidate;  // keep going: the smallest passing candidate wins
          passed = true;
        } else if (!passed && test.points >= 3 && test.bend_decades < least_bend) {
          // Nothing straight enough yet: remember the least bent range as the
          // fallback; its bend_decades above the limit tells the reader.
          least_bend = test.bend_decades;
          lower = candidate;
        }
        if (candidate <= finest) {
          break;
        }
      }
    }
  }

  std::vector<double> log_d;
  std::vector<double> log_n;
  for (const PsdRow& row : psd) {
    if (row.diameter >= lower && row.diameter <= upper && row.number_larger > 0 &&
        row.diameter > 0) {
      // Rows are ascending: the first and last fitted sizes bound the range
      // actually used, which is reported instead of the requested bounds.
      if (log_d.empty()) {
        fit.d_lo = row.diameter;
      }
      fit.d_hi = row.diameter;
      log_d.push_back(std::log10(row.diameter));
      log_n.push_back(std::log10(static_cast<double>(row.number_larger)));
    }
  }
  fit.points = log_d.size();
  if (log_d.empty()) {
    fit.dimension = fit.dimension_stderr = fit.r2 = not_a_number;
    fit.d_lo = lower > 0 ? lower : not_a_number;
    fit.d_hi = upper > 0 ? upper : not_a_number;
    fit.decades = fit.bend_decades = not_a_number;
    return fit;
  }
  fit.decades = std::log10(fit.d_hi / fit.d_lo);
  fit.bend_decades =
      fit.points >= 3 ? bend_over_range(psd, fit.d_lo, fit.d_hi).bend_decades : not_a_number;
  const LineFit line = fit_line(log_d, log_n);
  fit.dimension = -line.slope;  // log N = a - D log d
  fit.dimension_stderr = line.slope_stderr;
  fit.r2 = line.r2;
  return fit;
}

FractalFit fit_fractal_dimension(const ParticleSet& particles, double d_lo, double d_hi,
                                 double equal_size_tolerance) {
  return fit_fractal_dimension(particle_size_distribution(particles, equal_size_tolerance), d_lo,
                               d_hi, FractalRangeRule{});
}

}  // namespace crushdem::analysis
