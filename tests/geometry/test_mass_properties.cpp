// Mass properties of sphere unions: closed forms, the quadrature's error
// bound (kNumericalRelativeErrorBound) and principal frames.
#include "crushdem/geometry/mass_properties.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace crushdem::geometry {
namespace {

constexpr double pi = std::numbers::pi;

// Rotation by angle about a unit axis (Rodrigues), applied to v.
Vec3 rotate(const Vec3& v, const Vec3& axis, double angle) {
  const double c = std::cos(angle);
  const double s = std::sin(angle);
  return v * c + cross(axis, v) * s + axis * (dot(axis, v) * (1 - c));
}

Vec3 unit(Vec3 v) { return v * (1.0 / norm(v)); }

double component_along(const Vec3& v, int k) { return k == 0 ? v.x : (k == 1 ? v.y : v.z); }

double largest_abs(const Matrix3& m) {
  double big = 0;
  for (const auto& row : m) {
    for (double v : row) {
      big = std::max(big, std::abs(v));
    }
  }
  return big;
}

// Relative differences as documented for the bound: volume / V, centre / d_e,
// inertia / largest entry.
struct Difference {
  double volume;
  double centre;
  double inertia;
  [[nodiscard]] double worst() const { return std::max({volume, centre, inertia}); }
};

Difference difference(const MassProperties& a, const MassProperties& b) {
  const double de = std::cbrt(6 * b.volume / pi);
  double inertia = 0;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      inertia = std::max(inertia, std::abs(a.inertia[i][j] - b.inertia[i][j]));
    }
  }
  return {std::abs(a.volume - b.volume) / b.volume, norm(a.centre_of_mass - b.centre_of_mass) / de,
          inertia / largest_abs(b.inertia)};
}

TEST(MassProperties, SingleSphereIsExact) {
  const std::vector<SubSphere> s = {{{0.3, -0.2, 1.5}, 0.7}};
  const MassProperties m = union_mass_properties(s);
  const double volume = 4.0 / 3.0 * pi * 0.7 * 0.7 * 0.7;
  EXPECT_DOUBLE_EQ(m.volume, volume);
  EXPECT_DOUBLE_EQ(m.centre_of_mass.z, 1.5);
  for (int i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(m.inertia[i][i], 0.4 * volume * 0.49);
    EXPECT_EQ(m.inertia[i][(i + 1) % 3], 0.0);
  }
  // The quadrature on one sphere (breakpoints at the poles only).
  const MassProperties n = union_mass_properties(s, MassMethod::numerical);
  EXPECT_LT(difference(n, m).worst(), 1e-13);
}

TEST(MassProperties, TwoSphereVolumeIsSpheresMinusLens) {
  // Lens volume of two spheres at distance d (Weisstein, "Sphere-Sphere Intersection").
  const double r1 = 1.0;
  const double r2 = 0.6;
  for (double d : {0.5, 0.9, 1.2, 1.55}) {
    const double lens =
        pi * std::pow(r1 + r2 - d, 2) *
        (d * d + 2 * d * r2 - 3 * r2 * r2 + 2 * d * r1 + 6 * r1 * r2 - 3 * r1 * r1) / (12 * d);
    const double expected = 4.0 / 3.0 * pi * (r1 * r1 * r1 + r2 * r2 * r2) - lens;
    const std::vector<SubSphere> s = {{{0, 0, 0}, r1}, {{d, 0, 0}, r2}};
    EXPECT_NEAR(union_mass_properties(s).volume, expected, 1e-14 * expected) << "d = " << d;
  }
}

TEST(MassProperties, TwoSphereLimits) {
  // Separate spheres: the sum (parallel axis); one inside the other: the big one.
  const std::vector<SubSphere> apart = {{{-1, 0, 0}, 0.5}, {{1, 0, 0}, 0.5}};
  const MassProperties m = union_mass_properties(apart);
  const double v1 = 4.0 / 3.0 * pi * 0.125;
  EXPECT_DOUBLE_EQ(m.volume, 2 * v1);
  EXPECT_NEAR(m.inertia[0][0], 2 * 0.4 * v1 * 0.25, 1e-15);
  EXPECT_NEAR(m.inertia[1][1], 2 * (0.4 * v1 * 0.25 + v1), 1e-15);
  const std::vector<SubSphere> nested = {{{0.1, 0, 0}, 0.2}, {{0, 0, 0}, 1.0}};
  EXPECT_DOUBLE_EQ(union_mass_properties(nested).volume, 4.0 / 3.0 * pi);
}

TEST(MassProperties, TwoSphereClosedFormMatchesQuadrature) {
  // Oblique axes, so the quadrature's slices cut the lens at an angle.
  const Vec3 axis = unit({0.3, -0.5, 0.8});
  for (const auto& [r2, d] : std::vector<std::pair<double, double>>{
           {1.0, 1.0}, {1.0, 0.2}, {1.0, 1.99}, {0.5, 0.8}, {0.3, 0.75}, {0.7, 1.1}}) {
    const Vec3 offset = rotate({d, 0, 0}, axis, 0.7);
    const std::vector<SubSphere> s = {{{0.2, 0.1, -0.3}, 1.0}, {Vec3{0.2, 0.1, -0.3} + offset, r2}};
    const MassProperties exact = union_mass_properties(s, MassMethod::closed_form);
    const MassProperties numeric = union_mass_properties(s, MassMethod::numerical);
    EXPECT_LT(difference(numeric, exact).worst(), kNumericalRelativeErrorBound)
        << "r2 " << r2 << " d " << d;
  }
}

TEST(MassProperties, QuadratureConvergesOnThreeSpheres) {
  // A generic 3-sphere clump (unequal radii, no symmetry), and a 5-sphere one.
  const std::vector<std::vector<SubSphere>> shapes = {
      {{{0, 0, 0}, 1.0}, {{1.1, 0.3, 0.2}, 0.8}, {{0.4, 0.9, -0.5}, 0.6}},
      {{{0, 0, 0}, 1.0},
       {{1.2, 0.1, 0.3}, 0.7},
       {{-0.6, 0.8, 0.1}, 0.75},
       {{0.3, -0.7, 0.9}, 0.5},
       {{0.2, 0.2, -1.1}, 0.6}}};
  for (const auto& s : shapes) {
    const MassProperties reference = union_mass_properties(s, MassMethod::numerical, {48, 4});
    double previous = 1;
    for (int nodes : {4, 8, 16}) {
      const double error =
          difference(union_mass_properties(s, MassMethod::numerical, {nodes, 1}), reference)
              .worst();
      EXPECT_LT(error, previous) << nodes << " nodes";
      previous = error;
    }
    EXPECT_LT(difference(union_mass_properties(s), reference).worst(),
              kNumericalRelativeErrorBound);
  }
}

TEST(MassProperties, QuadratureIsIndependentOfSlicingDirection) {
  // The same clump rotated: the slices (planes z = const) cut it differently;
  // rotated back, the properties agree to the bound.
  const std::vector<SubSphere> s = {
      {{0, 0, 0}, 1.0}, {{1.1, 0.3, 0.2}, 0.8}, {{0.4, 0.9, -0.5}, 0.6}};
  const Vec3 axis = unit({1, 2, 3});
  const double angle = 1.1;
  std::vector<SubSphere> turned;
  for (const auto& t : s) {
    turned.push_back({rotate(t.centre, axis, angle), t.radius});
  }
  const MassProperties a = union_mass_properties(s);
  const MassProperties b = union_mass_properties(turned);
  EXPECT_NEAR(b.volume, a.volume, kNumericalRelativeErrorBound * a.volume);
  const Vec3 com = rotate(a.centre_of_mass, axis, angle);
  EXPECT_LT(norm(com - b.centre_of_mass), kNumericalRelativeErrorBound);
  // I_b = R I_a R^T: compare by applying both to the rotated basis vectors.
  for (int k = 0; k < 3; ++k) {
    const Vec3 e{k == 0 ? 1.0 : 0.0, k == 1 ? 1.0 : 0.0, k == 2 ? 1.0 : 0.0};
    const Vec3 ia{a.inertia[0][k], a.inertia[1][k], a.inertia[2][k]};  // I_a e_k
    const Vec3 re = rotate(e, axis, angle);
    const Vec3 ib{dot({b.inertia[0][0], b.inertia[0][1], b.inertia[0][2]}, re),
                  dot({b.inertia[1][0], b.inertia[1][1], b.inertia[1][2]}, re),
                  dot({b.inertia[2][0], b.inertia[2][1], b.inertia[2][2]}, re)};
    EXPECT_LT(norm(ib - rotate(ia, axis, angle)),
              kNumericalRelativeErrorBound * largest_abs(a.inertia));
  }
}

TEST(PrincipalFrame, DumbbellAxisIsThePrincipalAxisOfLeastMoment) {
  const Vec3 axis = unit({1, 1, 1});
  const std::vector<SubSphere> s = {{axis * -0.6, 0.5}, {axis * 0.6, 0.5}};
  const PrincipalFrame f = principal_frame(union_mass_properties(s).inertia);
  int least = 0;
  for (int k = 1; k < 3; ++k) {
    least = f.moments[k] < f.moments[least] ? k : least;
  }
  EXPECT_NEAR(std::abs(dot(f.axes[least], axis)), 1.0, 1e-12);
  EXPECT_NEAR(dot(f.axes[0], cross(f.axes[1], f.axes[2])), 1.0, 1e-12);  // right-handed
}

TEST(PrincipalFrame, SymmetricShapesKeepTheirAxes) {
  // Diagonal inertia with a degenerate pair, and with all three equal: the
  // input axes are kept (rotation = identity), so an axis-aligned template
  // keeps its frame.
  for (const Matrix3& inertia :
       {Matrix3{{{1, 0, 0}, {0, 2, 0}, {0, 0, 2}}}, Matrix3{{{3, 0, 0}, {0, 3, 0}, {0, 0, 1}}},
        Matrix3{{{2, 0, 0}, {0, 2, 0}, {0, 0, 2}}}, Matrix3{{{5, 0, 0}, {0, 1, 0}, {0, 0, 3}}}}) {
    const PrincipalFrame f = principal_frame(inertia);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(f.moments[k], inertia[k][k], 1e-14);
      EXPECT_NEAR(component_along(f.axes[k], k), 1.0, 1e-14);
    }
  }
}

}  // namespace
}  // namespace crushdem::geometry
