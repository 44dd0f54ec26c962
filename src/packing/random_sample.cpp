// Random sequential addition of rigid bodies (spheres and clumps) in a box or a
// cylinder; see random_sample.hpp and docs/samples.md.
//
// Orientation: Shoemake's uniform random rotation (Graphics Gems III, 1992).
// With u1, u2, u3 uniform on [0, 1),
//     q = (sqrt(u1) cos 2 pi u3, sqrt(1 - u1) sin 2 pi u2,
//          sqrt(1 - u1) cos 2 pi u2, sqrt(u1) sin 2 pi u3)
// is uniform on the unit 3-sphere, i.e. Haar-uniform on SO(3): the pairs
// (x, y) and (w, z) have squared norms 1 - u1 and u1, and a point uniform on S^3
// has the squared norm of two of its coordinates uniform on [0, 1] and the angle
// of each pair uniform and independent.
//
// Overlap test: a candidate sub-sphere (centre p, radius r) is refused by a
// placed one (p', r') when |p - p'| < r + r' + g min(r, r'), g the gap fraction.
// Every such distance is at most (2 + g) r_max, r_max the largest sub-sphere
// radius a body of the sample can have, so a grid with cells at least that wide
// finds all candidates' neighbours in the 27 cells around the candidate's cell.
// Placed centres are kept in per-cell linked lists (head per cell, next per
// sub-sphere) in order of insertion.
#include "crushdem/packing/random_sample.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <system_error>

#include "crushdem/core/error.hpp"
#include "crushdem/geometry/shape_template.hpp"

namespace crushdem::packing {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

// Shortest round-trip text of a number, for error messages.
std::string number(double value) {
  std::array<char, 32> buffer{};
  const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  if (result.ec != std::errc{}) {
    return "?";
  }
  return {buffer.data(), result.ptr};
}

// Four significant digits, for fractions in messages.
std::string rounded(double value) {
  std::array<char, 32> buffer{};
  const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value,
                                    std::chars_format::general, 4);
  if (result.ec != std::errc{}) {
    return "?";
  }
  return {buffer.data(), result.ptr};
}

std::string vec_text(const Vec3& v) {
  return "(" + number(v.x) + ", " + number(v.y) + ", " + number(v.z) + ")";
}

// Doubles uniform on [0, 1) from the top 53 bits of the engine's output: the
// same numbers with every standard library, unlike uniform_real_distribution.
class UniformSource {
 public:
  explicit UniformSource(std::uint64_t seed) : engine_(seed) {}
  double next() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

 private:
  std::mt19937_64 engine_;
};

Quaternion random_orientation(UniformSource& random) {
  const double u1 = random.next();
  const double u2 = random.next();
  const double u3 = random.next();
  const double a = std::sqrt(1.0 - u1);
  const double b = std::sqrt(u1);
  const Quaternion q{b * std::cos(2 * kPi * u3), a * std::sin(2 * kPi * u2),
                     a * std::cos(2 * kPi * u2), b * std::sin(2 * kPi * u3)};
  return q.normalized();
}

struct Bounds {
  Vec3 lo;
  Vec3 hi;
};

Bounds region_bounds(const SampleRegion& region) {
  if (const auto* box = std::get_if<BoxRegion>(&region)) {
    return {box->lo, box->hi};
  }
  const auto& c = std::get<CylinderRegion>(region);
  return {{c.centre_x - c.radius, c.centre_y - c.radius, c.z_lo},
          {c.centre_x + c.radius, c.centre_y + c.radius, c.z_hi}};
}

void check_region(const SampleRegion& region, const std::string& source) {
  if (const auto* box = std::get_if<BoxRegion>(&region)) {
    const std::array<double, 6> values{box->lo.x, box->lo.y, box->lo.z,
                                       box->hi.x, box->hi.y, box->hi.z};
    const bool finite =
        std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
    if (!finite || !(box->hi.x > box->lo.x) || !(box->hi.y > box->lo.y) ||
        !(box->hi.z > box->lo.z)) {
      throw InputError(source, "sample.region",
                       "box lo " + vec_text(box->lo) + ", hi " + vec_text(box->hi),
                       "a box with finite corners and hi > lo on every axis [m]");
    }
    return;
  }
  const auto& c = std::get<CylinderRegion>(region);
  const std::string text = "cylinder centre (" + number(c.centre_x) + ", " + number(c.centre_y) +
                           "), radius " + number(c.radius) + ", z " + number(c.z_lo) + " to " +
                           number(c.z_hi);
  if (!std::isfinite(c.centre_x) || !std::isfinite(c.centre_y) || !std::isfinite(c.radius) ||
      !std::isfinite(c.z_lo) || !std::isfinite(c.z_hi) || !(c.radius > 0) || !(c.z_hi > c.z_lo)) {
    throw InputError(source, "sample.region", text,
                     "a cylinder with finite values, radius > 0 and z_hi > z_lo [m]");
  }
}

// True when the sub-sphere lies fully inside the region (touching the boundary
// counts as inside).
bool inside(const SampleRegion& region, const geometry::SubSphere& s) {
  const Vec3& p = s.centre;
  const double r = s.radius;
  if (const auto* box = std::get_if<BoxRegion>(&region)) {
    return p.x - r >= box->lo.x && p.x + r <= box->hi.x && p.y - r >= box->lo.y &&
           p.y + r <= box->hi.y && p.z - r >= box->lo.z && p.z + r <= box->hi.z;
  }
  const auto& c = std::get<CylinderRegion>(region);
  const double dx = p.x - c.centre_x;
  const double dy = p.y - c.centre_y;
  const double room = c.radius - r;
  return room >= 0 && dx * dx + dy * dy <= room * room && p.z - r >= c.z_lo && p.z + r <= c.z_hi;
}

// Largest bounding radius a body's centre of mass can have from every wall:
// half the smallest extent (box), min(radius, half height) (cylinder).
double region_half_extent(const SampleRegion& region) {
  if (const auto* box = std::get_if<BoxRegion>(&region)) {
    const Vec3 e = box->hi - box->lo;
    return 0.5 * std::min({e.x, e.y, e.z});
  }
  const auto& c = std::get<CylinderRegion>(region);
  return std::min(c.radius, 0.5 * (c.z_hi - c.z_lo));
}

// A centre of mass uniform in the region shrunk by `reach` on every side
// (reach <= region_half_extent).
Vec3 random_position(const SampleRegion& region, double reach, UniformSource& random) {
  if (const auto* box = std::get_if<BoxRegion>(&region)) {
    const double ux = random.next();
    const double uy = random.next();
    const double uz = random.next();
    const Vec3 span = box->hi - box->lo - Vec3{2 * reach, 2 * reach, 2 * reach};
    return {box->lo.x + reach + ux * std::max(span.x, 0.0),
            box->lo.y + reach + uy * std::max(span.y, 0.0),
            box->lo.z + reach + uz * std::max(span.z, 0.0)};
  }
  const auto& c = std::get<CylinderRegion>(region);
  const double u_radial = random.next();
  const double u_angle = random.next();
  const double u_axial = random.next();
  // Uniform in the disc of radius c.radius - reach: r = R sqrt(u).
  const double rho = std::max(c.radius - reach, 0.0) * std::sqrt(u_radial);
  const double angle = 2 * kPi * u_angle;
  const double height = std::max(c.z_hi - c.z_lo - 2 * reach, 0.0);
  return {c.centre_x + rho * std::cos(angle), c.centre_y + rho * std::sin(angle),
          c.z_lo + reach + u_axial * height};
}

// The body-frame sub-spheres of `shape` scaled to `diameter`.
void scaled_body_spheres(const geometry::ShapeTemplate& shape, double diameter,
                         std::vector<geometry::SubSphere>& out) {
  const double scale = diameter / shape.equivalent_diameter();
  out.clear();
  for (const auto& s : shape.spheres()) {
    out.push_back({s.centre * scale, s.radius * scale});
  }
}

void to_world(const std::vector<geometry::SubSphere>& body_spheres, const Vec3& position,
              const Quaternion& orientation, std::vector<geometry::SubSphere>& out) {
  out.clear();
  for (const auto& s : body_spheres) {
    out.push_back({position + orientation.rotate(s.centre), s.radius});
  }
}

// Uniform grid of placed sub-sphere centres over the region's bounding box.
class CentreGrid {
 public:
  // cell: at least the largest interaction distance [m]; the cell grows until
  // the grid has at most max_cells cells.
  CentreGrid(const Bounds& bounds, double cell, std::size_t max_cells, std::size_t capacity)
      : lo_(bounds.lo) {
    const Vec3 extent = bounds.hi - bounds.lo;
    const auto cells_along = [&](double length) { return std::max(1.0, std::ceil(length / cell)); };
    while (cells_along(extent.x) * cells_along(extent.y) * cells_along(extent.z) >
           static_cast<double>(max_cells)) {
      cell *= 1.25;
    }
    dims_ = {static_cast<std::size_t>(cells_along(extent.x)),
             static_cast<std::size_t>(cells_along(extent.y)),
             static_cast<std::size_t>(cells_along(extent.z))};
    inverse_cell_ = 1.0 / cell;
    head_.assign(dims_[0] * dims_[1] * dims_[2], kNone);
    spheres_.reserve(capacity);
    next_.reserve(capacity);
  }

  // True when no placed sub-sphere is closer to s than the minimum gap
  // gap_fraction * min(radii) (surface to surface).
  [[nodiscard]] bool clear_of(const geometry::SubSphere& s, double gap_fraction) const {
    const auto c = cell_of(s.centre);
    const std::size_t x0 = c[0] > 0 ? c[0] - 1 : 0;
    const std::size_t y0 = c[1] > 0 ? c[1] - 1 : 0;
    const std::size_t z0 = c[2] > 0 ? c[2] - 1 : 0;
    const std::size_t x1 = std::min(c[0] + 1, dims_[0] - 1);
    const std::size_t y1 = std::min(c[1] + 1, dims_[1] - 1);
    const std::size_t z1 = std::min(c[2] + 1, dims_[2] - 1);
    for (std::size_t iz = z0; iz <= z1; ++iz) {
      for (std::size_t iy = y0; iy <= y1; ++iy) {
        for (std::size_t ix = x0; ix <= x1; ++ix) {
          for (std::uint32_t j = head_[index(ix, iy, iz)]; j != kNone; j = next_[j]) {
            const geometry::SubSphere& o = spheres_[j];
            const Vec3 d = s.centre - o.centre;
            const double reach = s.radius + o.radius + gap_fraction * std::min(s.radius, o.radius);
            if (dot(d, d) < reach * reach) {
              return false;
            }
          }
        }
      }
    }
    return true;
  }

  void insert(const geometry::SubSphere& s) {
    const auto c = cell_of(s.centre);
    const std::size_t k = index(c[0], c[1], c[2]);
    next_.push_back(head_[k]);
    head_[k] = static_cast<std::uint32_t>(spheres_.size());
    spheres_.push_back(s);
  }

 private:
  [[nodiscard]] std::array<std::size_t, 3> cell_of(const Vec3& p) const {
    const auto along = [&](double offset, std::size_t n) {
      const double f = std::floor(offset * inverse_cell_);
      if (!(f > 0)) {
        return std::size_t{0};
      }
      return std::min(static_cast<std::size_t>(f), n - 1);
    };
    return {along(p.x - lo_.x, dims_[0]), along(p.y - lo_.y, dims_[1]),
            along(p.z - lo_.z, dims_[2])};
  }
  [[nodiscard]] std::size_t index(std::size_t ix, std::size_t iy, std::size_t iz) const {
    return ix + dims_[0] * (iy + dims_[1] * iz);
  }

  Vec3 lo_;
  double inverse_cell_ = 1;
  std::array<std::size_t, 3> dims_{1, 1, 1};
  std::vector<std::uint32_t> head_;
  std::vector<geometry::SubSphere> spheres_;
  std::vector<std::uint32_t> next_;
};

// Number fractions normalised to cumulative probabilities; validated.
std::vector<double> cumulative_fractions(std::size_t shape_count,
                                         const std::vector<double>& fractions,
                                         const std::string& source) {
  std::vector<double> cumulative(shape_count, 1.0);
  if (fractions.empty()) {
    return cumulative;  // every body has the first template
  }
  const auto text = [&] {
    std::string t = "[";
    for (std::size_t i = 0; i < fractions.size(); ++i) {
      t += (i > 0 ? ", " : "") + number(fractions[i]);
    }
    return t + "]";
  };
  if (fractions.size() != shape_count) {
    throw InputError(source, "sample.shape_fractions", text(),
                     "one number fraction per shape (" + std::to_string(shape_count) +
                         "), or none for all of the first shape");
  }
  double sum = 0;
  for (std::size_t i = 0; i < shape_count; ++i) {
    if (!std::isfinite(fractions[i]) || fractions[i] < 0) {
      throw InputError(source, "sample.shape_fractions", text(),
                       "finite fractions >= 0, not all zero");
    }
    sum += fractions[i];
    cumulative[i] = sum;
  }
  if (!(sum > 0) || !std::isfinite(sum)) {
    throw InputError(source, "sample.shape_fractions", text(),
                     "finite fractions >= 0, not all zero");
  }
  return cumulative;
}

// The first shape whose cumulative fraction exceeds u * total (u in [0, 1)).
std::uint32_t draw_shape(const std::vector<double>& cumulative, double u) {
  const double target = u * cumulative.back();
  for (std::size_t i = 0; i < cumulative.size(); ++i) {
    if (target < cumulative[i]) {
      return static_cast<std::uint32_t>(i);
    }
  }
  // Rounding of u * total up to total: the last shape with a positive fraction.
  std::size_t i = cumulative.size() - 1;
  while (i > 0 && cumulative[i] == cumulative[i - 1]) {
    --i;
  }
  return static_cast<std::uint32_t>(i);
}

// A lower bound of the distance from the centre of mass to any plane tangent
// to the body: the support function h(n) = max_i (c_i.n + r_i) is at least
// r_i - |c_i| for every sub-sphere i, and at least 0 (the centre of mass is
// an average of the body's points, so some lie on the far side of any plane
// through it). A wall nearer than this cuts the body in every orientation, so
// drawing centres in the region shrunk by it loses no placement that fits.
double inner_reach(const geometry::ShapeTemplate& shape) {
  double reach = 0;
  for (const auto& s : shape.spheres()) {
    reach = std::max(reach, s.radius - norm(s.centre));
  }
  return reach;
}

double max_sphere_radius(const geometry::ShapeTemplate& shape) {
  double r = 0;
  for (const auto& s : shape.spheres()) {
    r = std::max(r, s.radius);
  }
  return r;
}

}  // namespace

double region_volume(const SampleRegion& region) {
  if (const auto* box = std::get_if<BoxRegion>(&region)) {
    const Vec3 e = box->hi - box->lo;
    return e.x * e.y * e.z;
  }
  const auto& c = std::get<CylinderRegion>(region);
  return kPi * c.radius * c.radius * (c.z_hi - c.z_lo);
}

double solid_volume(const std::vector<geometry::ShapeTemplate>& templates,
                    std::span<const PlacedBody> bodies) {
  double volume = 0;
  for (const auto& body : bodies) {
    const auto& shape = templates.at(body.shape);
    const double scale = body.diameter / shape.equivalent_diameter();
    volume += shape.volume() * scale * scale * scale;
  }
  return volume;
}

double solid_fraction(const std::vector<geometry::ShapeTemplate>& templates,
                      std::span<const PlacedBody> bodies, const SampleRegion& region) {
  return solid_volume(templates, bodies) / region_volume(region);
}

std::vector<geometry::SubSphere> world_spheres(const geometry::ShapeTemplate& shape,
                                               const PlacedBody& body) {
  std::vector<geometry::SubSphere> local;
  std::vector<geometry::SubSphere> world;
  scaled_body_spheres(shape, body.diameter, local);
  to_world(local, body.position, body.orientation, world);
  return world;
}

std::vector<PlacedBody> random_sample(const std::vector<geometry::ShapeTemplate>& templates,
                                      const RandomSampleSettings& settings,
                                      const std::string& source) {
  // --- Validation: every user error before any work.
  if (templates.empty()) {
    throw InputError(source, "sample.shapes", "(none)", "at least one shape template");
  }
  if (templates.size() > kNone) {
    throw InputError(source, "sample.shapes", std::to_string(templates.size()),
                     "at most 2^32 - 1 shape templates");
  }
  if (settings.count == 0) {
    throw InputError(source, "sample.count", "0", "a number of bodies >= 1");
  }
  if (!std::isfinite(settings.d_min) || !(settings.d_min > 0)) {
    throw InputError(source, "sample.d_min", number(settings.d_min),
                     "a finite equivalent diameter > 0 [m]");
  }
  if (!std::isfinite(settings.d_max) || !(settings.d_max >= settings.d_min)) {
    throw InputError(source, "sample.d_max", number(settings.d_max),
                     "a finite equivalent diameter >= d_min = " + number(settings.d_min) + " [m]");
  }
  if (!std::isfinite(settings.min_gap_fraction) || !(settings.min_gap_fraction >= 0)) {
    throw InputError(source, "sample.min_gap_fraction", number(settings.min_gap_fraction),
                     "a finite fraction >= 0 of the smaller sub-sphere radius");
  }
  if (settings.max_attempts_per_body == 0) {
    throw InputError(source, "sample.max_attempts_per_body", "0", "a number of tries >= 1");
  }
  check_region(settings.region, source);
  const std::vector<double> cumulative =
      cumulative_fractions(templates.size(), settings.shape_fractions, source);
  const auto used = [&](std::size_t i) {
    return settings.shape_fractions.empty() ? i == 0 : settings.shape_fractions[i] > 0;
  };

  // A body of the largest diameter must fit in any orientation.
  const double half_extent = region_half_extent(settings.region);
  std::size_t max_sub_spheres = 0;
  double max_sub_radius = 0;  // [m] largest sub-sphere of the sample
  for (std::size_t i = 0; i < templates.size(); ++i) {
    if (!used(i)) {
      continue;
    }
    const auto& shape = templates[i];
    const double scale = settings.d_max / shape.equivalent_diameter();
    const double reach = shape.bounding_radius() * scale;
    if (reach > half_extent) {
      throw InputError(source, "sample.d_max", number(settings.d_max),
                       "a diameter whose body fits the region in any orientation: shape '" +
                           shape.name() + "' of d_e = d_max has a bounding radius of " +
                           number(reach) + " m, more than the region's half-extent " +
                           number(half_extent) + " m");
    }
    max_sub_spheres = std::max(max_sub_spheres, shape.spheres().size());
    max_sub_radius = std::max(max_sub_radius, max_sphere_radius(shape) * scale);
  }
  if (settings.count > (kNone - 1) / max_sub_spheres) {
    throw InputError(source, "sample.count", std::to_string(settings.count),
                     "at most " + std::to_string((kNone - 1) / max_sub_spheres) +
                         " bodies of these shapes (2^32 - 1 sub-spheres)");
  }

  // --- Draw every body's shape and diameter, then order by decreasing diameter.
  UniformSource random(settings.seed);
  std::vector<PlacedBody> bodies(settings.count);
  double drawn_volume = 0;
  std::size_t drawn_sub_spheres = 0;
  for (auto& body : bodies) {
    body.shape = draw_shape(cumulative, random.next());
    // (The min keeps rounding of the sum from passing d_max.)
    body.diameter = std::min(settings.d_min + random.next() * (settings.d_max - settings.d_min),
                             settings.d_max);
    const auto& shape = templates[body.shape];
    const double scale = body.diameter / shape.equivalent_diameter();
    drawn_volume += shape.volume() * scale * scale * scale;
    drawn_sub_spheres += shape.spheres().size();
  }
  const double volume = region_volume(settings.region);
  if (drawn_volume > volume) {
    throw InputError(source, "sample.count", std::to_string(settings.count),
                     "a count whose solid volume fits the region: the " +
                         std::to_string(settings.count) + " bodies drawn have a solid volume of " +
                         number(drawn_volume) + " m^3, " + rounded(drawn_volume / volume) +
                         " times the region's " + number(volume) +
                         " m^3; the region is too small or the sample too dense");
  }
  if (settings.d_min < settings.d_max) {
    // Stable: equal diameters keep their draw order.
    std::stable_sort(bodies.begin(), bodies.end(), [](const PlacedBody& a, const PlacedBody& b) {
      return a.diameter > b.diameter;
    });
  }

  // --- Random sequential addition.
  const double cell = (2 + settings.min_gap_fraction) * max_sub_radius * (1 + 1e-9);
  const std::size_t max_cells = std::max<std::size_t>(4096, 4 * drawn_sub_spheres);
  CentreGrid grid(region_bounds(settings.region), cell, max_cells, drawn_sub_spheres);
  std::vector<geometry::SubSphere> local;
  std::vector<geometry::SubSphere> candidate;
  double placed_volume = 0;
  for (std::size_t n = 0; n < bodies.size(); ++n) {
    PlacedBody& body = bodies[n];
    const auto& shape = templates[body.shape];
    const double scale = body.diameter / shape.equivalent_diameter();
    const double reach = settings.wall_fit == WallFit::any_orientation
                             ? shape.bounding_radius() * scale
                             : inner_reach(shape) * scale;
    scaled_body_spheres(shape, body.diameter, local);
    bool placed = false;
    for (std::size_t attempt = 0; attempt < settings.max_attempts_per_body && !placed; ++attempt) {
      const Vec3 position = random_position(settings.region, reach, random);
      const Quaternion orientation = random_orientation(random);
      to_world(local, position, orientation, candidate);
      // any_orientation: the shrunk region keeps every sub-sphere inside up to
      // rounding, the exact test makes "inside" hold without tolerance.
      const bool fits = std::all_of(candidate.begin(), candidate.end(), [&](const auto& s) {
        return inside(settings.region, s) && grid.clear_of(s, settings.min_gap_fraction);
      });
      if (fits) {
        for (const auto& s : candidate) {
          grid.insert(s);
        }
        body.position = position;
        body.orientation = orientation;
        placed = true;
      }
    }
    if (!placed) {
      throw InputError(
          source, "sample.count", std::to_string(settings.count),
          "a count the region can hold: only " + std::to_string(n) + " of " +
              std::to_string(settings.count) + " bodies were placed (solid fraction " +
              rounded(placed_volume / volume) + ") before body " + std::to_string(n + 1) +
              " (shape '" + shape.name() + "', d = " + number(body.diameter) + " m) failed " +
              std::to_string(settings.max_attempts_per_body) +
              " tries; the region is too small or the sample too dense for random placement: "
              "lower sample.count or the diameters, or enlarge the region");
    }
    placed_volume += shape.volume() * scale * scale * scale;
  }
  return bodies;
}

}  // namespace crushdem::packing
