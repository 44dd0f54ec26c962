// Mass properties of a union of spheres.
//
// One sphere (radius r): V = 4/3 pi r^3, I = 2/5 V r^2 on every axis.
//
// Two spheres (radii r1, r2, centres a distance d apart, |r1 - r2| < d < r1 + r2):
// the radical plane s = a = (d^2 + r1^2 - r2^2) / (2 d) (s measured from centre 1
// along the axis u) splits the union into two disjoint pieces: sphere 1 where
// s <= a and sphere 2 where s >= a (a point of sphere 2 with s < a has
// |p|^2 - r1^2 < |p - d u|^2 - r2^2 <= 0, so it is inside sphere 1). Each piece is
// a sphere "segment" {x <= h} of a sphere of radius r centred at 0, integrated in
// discs of area pi (r^2 - x^2):
//   V(h)     = pi (r^2 h - h^3/3 + 2 r^3/3)
//   Int x    = pi (r^2 h^2/2 - h^4/4 - r^4/4)
//   Int x^2  = pi (r^2 h^3/3 - h^5/5 + 2 r^5/15)
//   Int y^2  = pi/4 (r^4 h - 2 r^2 h^3/3 + h^5/5 + 8 r^5/15)  (a disc gives pi rho^4/4)
// with h1 = a for sphere 1 and h2 = d - a for sphere 2 (mirrored: s = d - x).
// The union is axisymmetric: the axial and transverse second moments give the
// inertia. Touching or separate spheres are summed; a sphere inside the other
// contributes nothing.
//
// Three or more spheres: slice the union by planes z = const. A slice is a
// union of discs, whose area and first and second moments are computed exactly
// (to rounding) by Green's theorem on the uncovered arcs of each circle:
//   A = 1/2 Int (x dy - y dx), Int x dA = Int x^2/2 dy, Int y dA = -Int y^2/2 dx,
//   Int x^2 dA = Int x^3/3 dy, Int y^2 dA = -Int y^3/3 dx, Int xy dA = Int x^2 y/2 dy,
// the arc integrands being trigonometric polynomials of degree <= 4, integrated
// by 12-point Gauss-Legendre on sub-arcs of at most pi/4 (error ~1e-16).
// The slice moments are piecewise analytic in z: they change form only at
//   - the poles z_i +- r_i of each sphere,
//   - the z-extremes of each circle where two spheres intersect (two slice circles
//     become tangent there: a square-root singularity),
//   - the z of each point common to three spheres (arc end points swap).
// Between consecutive breakpoints the integral over z uses Gauss-Legendre on
// t in [0, 1] after the substitution z = a + (b - a) t^2 (3 - 2 t), whose zero
// derivative at both ends turns the sqrt(z - a) end behaviour into an analytic
// one, so the rule converges exponentially in its node count instead of as
// n^-3. With 24 nodes the relative error on volume, centre of mass (relative to
// d_e) and inertia (relative to the largest moment) is below 1e-9
// (kNumericalRelativeErrorBound), checked in tests/geometry against the
// closed forms (rotated, so the slices are oblique) and against refined runs.
#include "crushdem/geometry/mass_properties.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <map>
#include <numbers>
#include <utility>
#include <vector>

namespace crushdem::geometry {

namespace {

constexpr double pi = std::numbers::pi;

// Raw moments about the origin of some working frame.
struct RawMoments {
  double volume = 0;
  std::array<double, 3> first = {};  // Int x_i dV
  Matrix3 second = {};               // Int x_i x_j dV
};

MassProperties from_raw(const RawMoments& raw, const Vec3& origin) {
  MassProperties out;
  out.volume = raw.volume;
  const std::array<double, 3> c = {raw.first[0] / raw.volume, raw.first[1] / raw.volume,
                                   raw.first[2] / raw.volume};
  Matrix3 cov{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      cov[i][j] = raw.second[i][j] - raw.volume * c[i] * c[j];
    }
  }
  const double trace = cov[0][0] + cov[1][1] + cov[2][2];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      out.inertia[i][j] = (i == j ? trace : 0.0) - cov[i][j];
    }
  }
  out.centre_of_mass = origin + Vec3{c[0], c[1], c[2]};
  return out;
}

MassProperties sphere_properties(const SubSphere& s) {
  MassProperties out;
  out.volume = 4.0 / 3.0 * pi * s.radius * s.radius * s.radius;
  out.centre_of_mass = s.centre;
  const double moment = 0.4 * out.volume * s.radius * s.radius;
  for (int i = 0; i < 3; ++i) {
    out.inertia[i][i] = moment;
  }
  return out;
}

// Sum of disjoint bodies' properties (parallel axis theorem).
MassProperties combined(std::span<const MassProperties> parts) {
  RawMoments raw;
  for (const auto& p : parts) {
    raw.volume += p.volume;
    const std::array<double, 3> c = {p.centre_of_mass.x, p.centre_of_mass.y, p.centre_of_mass.z};
    const double trace_inertia = p.inertia[0][0] + p.inertia[1][1] + p.inertia[2][2];
    for (int i = 0; i < 3; ++i) {
      raw.first[i] += p.volume * c[i];
      for (int j = 0; j < 3; ++j) {
        // covariance = tr(I)/2 * 1 - I
        const double cov = (i == j ? 0.5 * trace_inertia : 0.0) - p.inertia[i][j];
        raw.second[i][j] += cov + p.volume * c[i] * c[j];
      }
    }
  }
  return from_raw(raw, Vec3{});
}

struct Segment {
  double volume;
  double first;    // Int x dV
  double axial;    // Int x^2 dV
  double lateral;  // Int y^2 dV
};

// The part x <= h of the sphere of radius r centred at 0 (formulas at the top).
Segment segment(double r, double h) {
  const double r2 = r * r;
  const double h2 = h * h;
  return {
      pi * (r2 * h - h2 * h / 3.0 + 2.0 * r2 * r / 3.0),
      pi * (r2 * h2 / 2.0 - h2 * h2 / 4.0 - r2 * r2 / 4.0),
      pi * (r2 * h2 * h / 3.0 - h2 * h2 * h / 5.0 + 2.0 * r2 * r2 * r / 15.0),
      pi / 4.0 *
          (r2 * r2 * h - 2.0 * r2 * h2 * h / 3.0 + h2 * h2 * h / 5.0 + 8.0 * r2 * r2 * r / 15.0)};
}

MassProperties two_sphere_properties(const SubSphere& s1, const SubSphere& s2) {
  const Vec3 axis = s2.centre - s1.centre;
  const double d = norm(axis);
  if (d >= s1.radius + s2.radius) {
    const std::array<MassProperties, 2> parts = {sphere_properties(s1), sphere_properties(s2)};
    return combined(parts);
  }
  if (d <= std::abs(s1.radius - s2.radius)) {
    return sphere_properties(s1.radius >= s2.radius ? s1 : s2);
  }
  const Vec3 u = axis * (1.0 / d);
  const double a = (d * d + s1.radius * s1.radius - s2.radius * s2.radius) / (2.0 * d);
  const Segment p1 = segment(s1.radius, a);
  const Segment p2 = segment(s2.radius, d - a);  // in x'' = d - s
  const double volume = p1.volume + p2.volume;
  const double first = p1.first + d * p2.volume - p2.first;
  const double axial = p1.axial + d * d * p2.volume - 2.0 * d * p2.first + p2.axial;
  const double lateral = p1.lateral + p2.lateral;
  const double mean = first / volume;
  const double axial_about_com = axial - volume * mean * mean;

  MassProperties out;
  out.volume = volume;
  out.centre_of_mass = s1.centre + u * mean;
  const std::array<double, 3> n = {u.x, u.y, u.z};
  // covariance C = axial_c u u^T + lateral (1 - u u^T); I = tr(C) 1 - C
  const double trace = axial_about_com + 2.0 * lateral;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const double cov =
          axial_about_com * n[i] * n[j] + lateral * ((i == j ? 1.0 : 0.0) - n[i] * n[j]);
      out.inertia[i][j] = (i == j ? trace : 0.0) - cov;
    }
  }
  return out;
}

// Gauss-Legendre nodes and weights on [0, 1] (Newton on P_n; cached).
struct Rule {
  std::vector<double> nodes;
  std::vector<double> weights;
};

const Rule& gauss_legendre(int n) {
  thread_local std::map<int, Rule> cache;
  auto it = cache.find(n);
  if (it != cache.end()) {
    return it->second;
  }
  Rule rule;
  rule.nodes.resize(static_cast<std::size_t>(n));
  rule.weights.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    double x = std::cos(pi * (i + 0.75) / (n + 0.5));
    double dp = 1;
    for (int iter = 0; iter < 100; ++iter) {
      double p0 = 1;
      double p1 = x;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      const double pn = n == 1 ? x : p1;
      const double pnm1 = n == 1 ? 1.0 : p0;
      dp = n * (x * pn - pnm1) / (x * x - 1.0);
      const double step = pn / dp;
      x -= step;
      if (std::abs(step) < 1e-16) {
        break;
      }
    }
    rule.nodes[static_cast<std::size_t>(i)] = 0.5 * (1.0 - x);
    rule.weights[static_cast<std::size_t>(i)] = 1.0 / ((1.0 - x * x) * dp * dp);
  }
  return cache.emplace(n, std::move(rule)).first->second;
}

struct Disc {
  double x;
  double y;
  double radius;
};

// Area and first/second moments of one z-slice (a union of discs).
struct SliceMoments {
  double area = 0;
  double sx = 0;
  double sy = 0;
  double sxx = 0;
  double syy = 0;
  double sxy = 0;
};

void add_arc(const Disc& disc, double theta0, double theta1, SliceMoments& m) {
  const Rule& rule = gauss_legendre(12);
  const int pieces = std::max(1, static_cast<int>(std::ceil((theta1 - theta0) / (pi / 4.0))));
  const double width = (theta1 - theta0) / pieces;
  const double rho = disc.radius;
  for (int p = 0; p < pieces; ++p) {
    const double start = theta0 + p * width;
    for (std::size_t k = 0; k < rule.nodes.size(); ++k) {
      const double theta = start + width * rule.nodes[k];
      const double w = width * rule.weights[k];
      const double c = std::cos(theta);
      const double s = std::sin(theta);
      const double x = disc.x + rho * c;
      const double y = disc.y + rho * s;
      m.area += w * 0.5 * rho * (x * c + y * s);
      m.sx += w * 0.5 * x * x * rho * c;
      m.sy += w * 0.5 * y * y * rho * s;
      m.sxx += w * x * x * x / 3.0 * rho * c;
      m.syy += w * y * y * y / 3.0 * rho * s;
      m.sxy += w * 0.5 * x * x * y * rho * c;
    }
  }
}

SliceMoments slice_moments(const std::vector<Disc>& discs) {
  SliceMoments m;
  std::vector<std::pair<double, double>> covered;
  for (std::size_t i = 0; i < discs.size(); ++i) {
    const Disc& di = discs[i];
    covered.clear();
    bool hidden = false;
    for (std::size_t j = 0; j < discs.size() && !hidden; ++j) {
      if (j == i) {
        continue;
      }
      const Disc& dj = discs[j];
      const double dx = dj.x - di.x;
      const double dy = dj.y - di.y;
      const double d = std::hypot(dx, dy);
      if (d >= di.radius + dj.radius) {
        continue;
      }
      if (d + di.radius <= dj.radius) {
        // i inside j; of two identical discs the later one is the hidden one
        hidden = !(d == 0 && di.radius == dj.radius) || j < i;
        continue;
      }
      if (d + dj.radius <= di.radius) {
        continue;
      }
      const double cos_half =
          (d * d + di.radius * di.radius - dj.radius * dj.radius) / (2.0 * d * di.radius);
      const double half = std::acos(std::clamp(cos_half, -1.0, 1.0));
      double lo = std::atan2(dy, dx) - half;
      lo -= 2.0 * pi * std::floor(lo / (2.0 * pi));
      const double hi = lo + 2.0 * half;
      if (hi > 2.0 * pi) {
        covered.emplace_back(lo, 2.0 * pi);
        covered.emplace_back(0.0, hi - 2.0 * pi);
      } else {
        covered.emplace_back(lo, hi);
      }
    }
    if (hidden) {
      continue;
    }
    std::sort(covered.begin(), covered.end());
    double free_from = 0;
    for (const auto& [lo, hi] : covered) {
      if (lo > free_from) {
        add_arc(di, free_from, lo, m);
      }
      free_from = std::max(free_from, hi);
    }
    if (free_from < 2.0 * pi) {
      add_arc(di, free_from, 2.0 * pi, m);
    }
  }
  return m;
}

// z-values where the slice moments change form (see the top of the file).
std::vector<double> breakpoints(const std::vector<SubSphere>& s) {
  std::vector<double> z;
  const std::size_t n = s.size();
  auto intersects = [&](std::size_t i, std::size_t j) {
    const double d = norm(s[j].centre - s[i].centre);
    return d < s[i].radius + s[j].radius && d > std::abs(s[i].radius - s[j].radius);
  };
  for (std::size_t i = 0; i < n; ++i) {
    z.push_back(s[i].centre.z - s[i].radius);
    z.push_back(s[i].centre.z + s[i].radius);
    for (std::size_t j = i + 1; j < n; ++j) {
      if (!intersects(i, j)) {
        continue;
      }
      const Vec3 axis = s[j].centre - s[i].centre;
      const double d = norm(axis);
      const Vec3 u = axis * (1.0 / d);
      const double a = (d * d + s[i].radius * s[i].radius - s[j].radius * s[j].radius) / (2.0 * d);
      const double circle = std::sqrt(std::max(0.0, s[i].radius * s[i].radius - a * a));
      const double extent = circle * std::sqrt(std::max(0.0, 1.0 - u.z * u.z));
      const double mid = s[i].centre.z + a * u.z;
      z.push_back(mid - extent);
      z.push_back(mid + extent);
    }
  }
  // Points common to three spheres (trilateration).
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      if (!intersects(i, j)) {
        continue;
      }
      for (std::size_t k = j + 1; k < n; ++k) {
        if (!intersects(i, k) || !intersects(j, k)) {
          continue;
        }
        const Vec3 p1 = s[i].centre;
        const Vec3 e12 = s[j].centre - p1;
        const double d = norm(e12);
        const Vec3 ex = e12 * (1.0 / d);
        const Vec3 p13 = s[k].centre - p1;
        const double ix = dot(ex, p13);
        Vec3 ey = p13 - ex * ix;
        const double jy = norm(ey);
        if (jy < 1e-12 * d) {
          continue;  // collinear centres: the common points form circles already counted
        }
        ey = ey * (1.0 / jy);
        const Vec3 ez = cross(ex, ey);
        const double r1 = s[i].radius;
        const double r2 = s[j].radius;
        const double r3 = s[k].radius;
        const double x = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d);
        const double y = (r1 * r1 - r3 * r3 + ix * ix + jy * jy) / (2.0 * jy) - ix / jy * x;
        const double h2 = r1 * r1 - x * x - y * y;
        if (h2 < 0) {
          continue;
        }
        const Vec3 base = p1 + ex * x + ey * y;
        const double h = std::sqrt(h2);
        z.push_back(base.z + ez.z * h);
        z.push_back(base.z - ez.z * h);
      }
    }
  }
  double lo = z.front();
  double hi = z.front();
  for (std::size_t i = 0; i < n; ++i) {
    lo = std::min(lo, s[i].centre.z - s[i].radius);
    hi = std::max(hi, s[i].centre.z + s[i].radius);
  }
  for (double& v : z) {
    v = std::clamp(v, lo, hi);
  }
  std::sort(z.begin(), z.end());
  const double merge = 1e-12 * (hi - lo);
  std::vector<double> unique;
  for (double v : z) {
    if (unique.empty() || v - unique.back() > merge) {
      unique.push_back(v);
    }
  }
  unique.back() = hi;
  return unique;
}

MassProperties numerical_properties(std::span<const SubSphere> input,
                                    const QuadratureSettings& settings) {
  assert(settings.nodes_per_interval >= 1 && settings.pieces_per_interval >= 1);
  // Work about the mean of the centres, to keep the moments well conditioned.
  Vec3 origin;
  for (const auto& s : input) {
    origin += s.centre;
  }
  origin *= 1.0 / static_cast<double>(input.size());
  std::vector<SubSphere> spheres;
  spheres.reserve(input.size());
  for (const auto& s : input) {
    spheres.push_back({s.centre - origin, s.radius});
  }

  const std::vector<double> cuts = breakpoints(spheres);
  const Rule& rule = gauss_legendre(settings.nodes_per_interval);
  RawMoments raw;
  std::vector<Disc> discs;
  for (std::size_t b = 0; b + 1 < cuts.size(); ++b) {
    const double piece = (cuts[b + 1] - cuts[b]) / settings.pieces_per_interval;
    for (int p = 0; p < settings.pieces_per_interval; ++p) {
      const double start = cuts[b] + p * piece;
      for (std::size_t k = 0; k < rule.nodes.size(); ++k) {
        const double t = rule.nodes[k];
        const double z = start + piece * t * t * (3.0 - 2.0 * t);
        const double w = piece * 6.0 * t * (1.0 - t) * rule.weights[k];
        discs.clear();
        for (const auto& s : spheres) {
          const double dz = z - s.centre.z;
          const double rho2 = s.radius * s.radius - dz * dz;
          if (rho2 > 0) {
            discs.push_back({s.centre.x, s.centre.y, std::sqrt(rho2)});
          }
        }
        const SliceMoments m = slice_moments(discs);
        raw.volume += w * m.area;
        raw.first[0] += w * m.sx;
        raw.first[1] += w * m.sy;
        raw.first[2] += w * z * m.area;
        raw.second[0][0] += w * m.sxx;
        raw.second[1][1] += w * m.syy;
        raw.second[2][2] += w * z * z * m.area;
        raw.second[0][1] += w * m.sxy;
        raw.second[0][2] += w * z * m.sx;
        raw.second[1][2] += w * z * m.sy;
      }
    }
  }
  raw.second[1][0] = raw.second[0][1];
  raw.second[2][0] = raw.second[0][2];
  raw.second[2][1] = raw.second[1][2];
  return from_raw(raw, origin);
}

}  // namespace

MassProperties union_mass_properties(std::span<const SubSphere> spheres, MassMethod method,
                                     const QuadratureSettings& settings) {
  assert(!spheres.empty());
  if (method == MassMethod::numerical) {
    return numerical_properties(spheres, settings);
  }
  assert(method == MassMethod::automatic || spheres.size() <= 2);
  if (spheres.size() == 1) {
    return sphere_properties(spheres[0]);
  }
  if (spheres.size() == 2) {
    return two_sphere_properties(spheres[0], spheres[1]);
  }
  return numerical_properties(spheres, settings);
}

PrincipalFrame principal_frame(const Matrix3& inertia) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      m(i, j) = 0.5 * (inertia[i][j] + inertia[j][i]);
    }
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(m);
  const Eigen::Vector3d values = solver.eigenvalues();  // ascending
  const Eigen::Matrix3d vectors = solver.eigenvectors();
  const double scale = values.cwiseAbs().maxCoeff();
  // Moments closer than this are one degenerate eigenspace (axisymmetric or
  // cubic inertia); its axes are then taken from the input axes.
  const double tolerance = 1e-8 * scale;
  const bool low_pair = values(1) - values(0) <= tolerance;
  const bool high_pair = values(2) - values(1) <= tolerance;

  std::array<Eigen::Vector3d, 3> w;
  if (low_pair && high_pair) {
    w = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()};
  } else if (low_pair || high_pair) {
    const Eigen::Vector3d n = vectors.col(low_pair ? 2 : 0);
    int best = 0;
    for (int k = 1; k < 3; ++k) {
      if (std::abs(n(k)) < std::abs(n(best))) {
        best = k;
      }
    }
    const Eigen::Vector3d u1 = (Eigen::Vector3d::Unit(best) - n(best) * n).normalized();
    w = {n, u1, n.cross(u1)};
  } else {
    w = {vectors.col(0), vectors.col(1), vectors.col(2)};
  }

  // Order and sign the axes to lie closest to x, y, z; keep the frame right-handed.
  std::array<int, 3> perm = {0, 1, 2};
  std::array<int, 3> best_perm = perm;
  double best_score = -1;
  do {
    const double score =
        std::abs(w[perm[0]](0)) + std::abs(w[perm[1]](1)) + std::abs(w[perm[2]](2));
    if (score > best_score + 1e-12) {
      best_score = score;
      best_perm = perm;
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  std::array<Eigen::Vector3d, 3> axes;
  for (int i = 0; i < 3; ++i) {
    axes[i] = w[best_perm[i]];
    if (axes[i](i) < 0) {
      axes[i] = -axes[i];
    }
  }
  if (axes[0].dot(axes[1].cross(axes[2])) < 0) {
    int weakest = 0;
    for (int i = 1; i < 3; ++i) {
      if (std::abs(axes[i](i)) < std::abs(axes[weakest](weakest))) {
        weakest = i;
      }
    }
    axes[weakest] = -axes[weakest];
  }

  PrincipalFrame frame;
  for (int i = 0; i < 3; ++i) {
    frame.axes[i] = {axes[i](0), axes[i](1), axes[i](2)};
    frame.moments[i] = axes[i].dot(m * axes[i]);
  }
  return frame;
}

}  // namespace crushdem::geometry
