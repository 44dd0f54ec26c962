// Closest point on a triangle (Ericson's Voronoi-region method) against brute
// force sampling of the triangle, in all 7 regions; sphere-triangle contact.
#include "crushdem/geometry/triangle.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <set>

namespace crushdem::geometry {
namespace {

Vec3 unit(const Vec3& v) { return v * (1.0 / norm(v)); }

struct Triangle {
  std::array<Vec3, 3> v;
};

// An acute and an obtuse (150 degrees at vertex 0) scalene triangle, off the axes.
const std::array<Triangle, 2> triangles = {{
    {{Vec3{0.1, -0.2, 0.3}, Vec3{1.3, 0.1, 0.2}, Vec3{0.4, 0.9, -0.1}}},
    {{Vec3{0.0, 0.0, 0.0}, Vec3{1.0, 0.2, 0.1},
      Vec3{3.0 * std::cos(2.618), 3.0 * std::sin(2.618), 0.4}}},
}};

// Minimum squared distance from p to the points a + (i/N) ab + (j/N) ac,
// i + j <= N (vertices and edges included exactly).
double brute_force_distance_squared(const Vec3& p, const Triangle& t, int n) {
  const Vec3 ab = t.v[1] - t.v[0];
  const Vec3 ac = t.v[2] - t.v[0];
  double best = HUGE_VAL;
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; i + j <= n; ++j) {
      const Vec3 q = t.v[0] + ab * (static_cast<double>(i) / n) + ac * (static_cast<double>(j) / n);
      const Vec3 d = p - q;
      best = std::min(best, dot(d, d));
    }
  }
  return best;
}

// The sampling's resolution: every point of the triangle is within this of a sample.
double sample_spacing(const Triangle& t, int n) {
  return (norm(t.v[1] - t.v[0]) + norm(t.v[2] - t.v[0])) / n;
}

void expect_consistent(const TriangleClosestPoint& q, const Vec3& p, const Triangle& t) {
  const auto& w = q.weights;
  EXPECT_NEAR(w[0] + w[1] + w[2], 1.0, 1e-14);
  for (double wi : w) {
    EXPECT_GE(wi, 0.0);
    EXPECT_LE(wi, 1.0);
  }
  const Vec3 from_weights = t.v[0] * w[0] + t.v[1] * w[1] + t.v[2] * w[2];
  EXPECT_LT(norm(from_weights - q.point), 1e-14);
  const Vec3 d = p - q.point;
  EXPECT_NEAR(dot(d, d), q.distance_squared, 1e-14);
  // The zero pattern of the weights matches the feature.
  switch (q.feature) {
    case TriangleFeature::face:
      EXPECT_GT(w[0], 0.0);
      EXPECT_GT(w[1], 0.0);
      EXPECT_GT(w[2], 0.0);
      break;
    case TriangleFeature::edge0:
    case TriangleFeature::edge1:
    case TriangleFeature::edge2:
      EXPECT_EQ(w[(feature_index(q.feature) + 2) % 3], 0.0);
      break;
    case TriangleFeature::vertex0:
    case TriangleFeature::vertex1:
    case TriangleFeature::vertex2:
      EXPECT_EQ(w[feature_index(q.feature)], 1.0);
      break;
  }
}

void expect_matches_brute_force(const Vec3& p, const Triangle& t, int n) {
  const TriangleClosestPoint q = closest_point_on_triangle(p, t.v[0], t.v[1], t.v[2]);
  expect_consistent(q, p, t);
  const double brute = std::sqrt(brute_force_distance_squared(p, t, n));
  const double exact = std::sqrt(q.distance_squared);
  EXPECT_LE(exact, brute + 1e-14);  // no sample is nearer than the closest point
  EXPECT_LE(brute - exact, sample_spacing(t, n));
}

TEST(ClosestPointOnTriangle, EachOfTheSevenVoronoiRegions) {
  constexpr int n = 600;
  for (const Triangle& t : triangles) {
    const Vec3 normal = triangle_normal(t.v[0], t.v[1], t.v[2]);
    const Vec3 centroid = (t.v[0] + t.v[1] + t.v[2]) * (1.0 / 3);
    for (double lift : {-0.35, 0.0, 0.2}) {
      // Face.
      {
        const Vec3 p = centroid + normal * lift;
        const TriangleClosestPoint q = closest_point_on_triangle(p, t.v[0], t.v[1], t.v[2]);
        EXPECT_EQ(q.feature, TriangleFeature::face);
        EXPECT_LT(norm(q.point - centroid), 1e-14);
        expect_matches_brute_force(p, t, n);
      }
      for (int k = 0; k < 3; ++k) {
        const Vec3& v = t.v[k];
        const Vec3& next = t.v[(k + 1) % 3];
        const Vec3& prev = t.v[(k + 2) % 3];
        // Vertex k: along the bisector of the outward directions of its edges.
        {
          const Vec3 out = -(unit(next - v) + unit(prev - v));
          const Vec3 p = v + unit(out) * 0.3 + normal * lift;
          const TriangleClosestPoint q = closest_point_on_triangle(p, t.v[0], t.v[1], t.v[2]);
          EXPECT_EQ(q.feature,
                    static_cast<TriangleFeature>(static_cast<int>(TriangleFeature::vertex0) + k));
          EXPECT_LT(norm(q.point - v), 1e-15);
          expect_matches_brute_force(p, t, n);
        }
        // Edge k (v_k to v_k+1): off its middle, away from the third vertex.
        {
          const Vec3 middle = (v + next) * 0.5;
          Vec3 out = unit(cross(next - v, normal));
          if (dot(out, prev - middle) > 0) {
            out = -out;
          }
          const Vec3 p = middle + out * 0.25 + normal * lift;
          const TriangleClosestPoint q = closest_point_on_triangle(p, t.v[0], t.v[1], t.v[2]);
          EXPECT_EQ(q.feature,
                    static_cast<TriangleFeature>(static_cast<int>(TriangleFeature::edge0) + k));
          EXPECT_LT(norm(q.point - middle), 1e-14);
          EXPECT_NEAR(q.weights[k], 0.5, 1e-14);
          EXPECT_NEAR(q.weights[(k + 1) % 3], 0.5, 1e-14);
          expect_matches_brute_force(p, t, n);
        }
      }
    }
  }
}

TEST(ClosestPointOnTriangle, RandomPointsAgreeWithBruteForce) {
  constexpr int n = 250;
  std::mt19937_64 rng(20240605);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const Triangle& t : triangles) {
    // Points in the triangle's bounding box, widened by its size on every side.
    Vec3 lo = t.v[0];
    Vec3 hi = t.v[0];
    for (const Vec3& v : t.v) {
      lo = Vec3{std::min(lo.x, v.x), std::min(lo.y, v.y), std::min(lo.z, v.z)};
      hi = Vec3{std::max(hi.x, v.x), std::max(hi.y, v.y), std::max(hi.z, v.z)};
    }
    const Vec3 middle = (lo + hi) * 0.5;
    const double size = norm(hi - lo);
    std::set<TriangleFeature> seen;
    for (int s = 0; s < 300; ++s) {
      const Vec3 p = middle + Vec3{u(rng), u(rng), u(rng)} * size;
      expect_matches_brute_force(p, t, n);
      seen.insert(closest_point_on_triangle(p, t.v[0], t.v[1], t.v[2]).feature);
    }
    EXPECT_EQ(seen.size(), 7u);  // the random points reached every region
  }
}

TEST(SphereTriangleContact, OverlapAndNormal) {
  const Triangle& t = triangles[0];
  const Vec3 normal = triangle_normal(t.v[0], t.v[1], t.v[2]);
  const Vec3 centroid = (t.v[0] + t.v[1] + t.v[2]) * (1.0 / 3);

  // Over the face, on either side: normal from the face to the centre.
  for (double side : {1.0, -1.0}) {
    const auto c =
        sphere_triangle_contact(centroid + normal * (0.1 * side), 0.15, t.v[0], t.v[1], t.v[2]);
    ASSERT_TRUE(c.has_value());
    EXPECT_NEAR(c->overlap, 0.05, 1e-14);
    EXPECT_LT(norm(c->normal - normal * side), 1e-14);
    EXPECT_EQ(c->closest.feature, TriangleFeature::face);
  }
  // Too far: no contact; exactly touching counts as no contact.
  EXPECT_FALSE(sphere_triangle_contact(centroid + normal * 0.1, 0.05, t.v[0], t.v[1], t.v[2]));
  EXPECT_FALSE(sphere_triangle_contact(centroid + normal * 0.125, 0.125, t.v[0], t.v[1], t.v[2]));
  // Centre on the triangle (within rounding): a face normal, not rounding noise.
  {
    const auto c = sphere_triangle_contact(centroid, 0.01, t.v[0], t.v[1], t.v[2]);
    ASSERT_TRUE(c.has_value());
    EXPECT_NEAR(c->overlap, 0.01, 1e-15);
    EXPECT_NEAR(std::abs(dot(c->normal, normal)), 1.0, 1e-15);
  }
  // Centre exactly in the plane of a horizontal triangle: the a -> b -> c normal.
  {
    const Vec3 a{0.0, 0.0, 0.5};
    const Vec3 b{1.0, 0.0, 0.5};
    const Vec3 c{0.0, 1.0, 0.5};
    const auto on = sphere_triangle_contact(Vec3{0.25, 0.25, 0.5}, 0.01, a, b, c);
    ASSERT_TRUE(on.has_value());
    EXPECT_EQ(on->normal.z, 1.0);
    const auto below = sphere_triangle_contact(Vec3{0.25, 0.25, 0.495}, 0.01, a, b, c);
    ASSERT_TRUE(below.has_value());
    EXPECT_EQ(below->normal.z, -1.0);
    EXPECT_NEAR(below->overlap, 0.005, 1e-15);
  }
  // Beyond a vertex: the normal points from the vertex to the centre.
  {
    const Vec3 out = unit(-(unit(t.v[1] - t.v[0]) + unit(t.v[2] - t.v[0])));
    const Vec3 centre = t.v[0] + out * 0.08;
    const auto c = sphere_triangle_contact(centre, 0.1, t.v[0], t.v[1], t.v[2]);
    ASSERT_TRUE(c.has_value());
    EXPECT_EQ(c->closest.feature, TriangleFeature::vertex0);
    EXPECT_NEAR(c->overlap, 0.02, 1e-14);
    EXPECT_LT(norm(c->normal - out), 1e-14);
  }
}

}  // namespace
}  // namespace crushdem::geometry
