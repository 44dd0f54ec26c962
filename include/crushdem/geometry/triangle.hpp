#pragma once
// Closest point on a triangle, and sphere-triangle contact.
//
// The closest point to p on triangle (a, b, c) follows Ericson, "Real-Time
// Collision Detection" (2005), section 5.1.5: the plane of the triangle is cut
// into 7 Voronoi regions (3 vertices, 3 edges, the face) and p is classified
// with the dot products
//     d1 = ab.ap, d2 = ac.ap, d3 = ab.bp, d4 = ac.bp, d5 = ab.cp, d6 = ac.cp
// and the signed areas va, vb, vc built from them, testing the vertex regions
// first, then the edges, and returning the projection onto the face last. Only
// dot products are needed (no normal, no square root), and the barycentric
// weights of the result come out of the same numbers.
//
// The weights (w0, w1, w2) satisfy q = w0 a + w1 b + w2 c, w_i >= 0, sum 1. A
// force F acting at q is carried by the vertices as w_i F: same resultant and
// the same moment about any point as F at q, which is how a membrane facet hands
// a particle's contact force to its three nodes.
//
// Edge k joins vertex k and vertex (k + 1) % 3: edge 0 = ab, edge 1 = bc,
// edge 2 = ca.
#include <array>
#include <cstdint>
#include <optional>

#include "crushdem/core/vec3.hpp"

namespace crushdem::geometry {

enum class TriangleFeature : std::uint8_t {
  face,
  edge0,    // a-b
  edge1,    // b-c
  edge2,    // c-a
  vertex0,  // a
  vertex1,  // b
  vertex2,  // c
};

[[nodiscard]] constexpr bool is_edge(TriangleFeature f) {
  return f == TriangleFeature::edge0 || f == TriangleFeature::edge1 || f == TriangleFeature::edge2;
}
[[nodiscard]] constexpr bool is_vertex(TriangleFeature f) {
  return f == TriangleFeature::vertex0 || f == TriangleFeature::vertex1 ||
         f == TriangleFeature::vertex2;
}
// Local index 0..2 of the edge or vertex (undefined for the face).
[[nodiscard]] constexpr int feature_index(TriangleFeature f) {
  switch (f) {
    case TriangleFeature::edge0:
    case TriangleFeature::vertex0:
      return 0;
    case TriangleFeature::edge1:
    case TriangleFeature::vertex1:
      return 1;
    case TriangleFeature::edge2:
    case TriangleFeature::vertex2:
      return 2;
    case TriangleFeature::face:
      break;
  }
  return -1;
}

struct TriangleClosestPoint {
  Vec3 point;                   // [m] closest point of the triangle to the query
  double distance_squared = 0;  // [m^2] |query - point|^2
  TriangleFeature feature = TriangleFeature::face;  // the Voronoi region of the query
  std::array<double, 3> weights = {};               // [-] barycentric weights of `point` on a, b, c
};

// Closest point on the (non-degenerate) triangle a, b, c to p (Ericson 5.1.5).
[[nodiscard]] inline TriangleClosestPoint closest_point_on_triangle(const Vec3& p, const Vec3& a,
                                                                    const Vec3& b, const Vec3& c) {
  auto result = [&p](const Vec3& q, TriangleFeature f, double w0, double w1, double w2) {
    const Vec3 d = p - q;
    return TriangleClosestPoint{q, dot(d, d), f, {w0, w1, w2}};
  };
  const Vec3 ab = b - a;
  const Vec3 ac = c - a;
  const Vec3 ap = p - a;
  const double d1 = dot(ab, ap);
  const double d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) {
    return result(a, TriangleFeature::vertex0, 1, 0, 0);
  }
  const Vec3 bp = p - b;
  const double d3 = dot(ab, bp);
  const double d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) {
    return result(b, TriangleFeature::vertex1, 0, 1, 0);
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return result(a + v * ab, TriangleFeature::edge0, 1 - v, v, 0);
  }
  const Vec3 cp = p - c;
  const double d5 = dot(ab, cp);
  const double d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) {
    return result(c, TriangleFeature::vertex2, 0, 0, 1);
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return result(a + w * ac, TriangleFeature::edge2, 1 - w, 0, w);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return result(b + w * (c - b), TriangleFeature::edge1, 0, 1 - w, w);
  }
  // Inside the face: va, vb, vc are proportional to the barycentric weights.
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom;
  const double w = vc * denom;
  return result(a + v * ab + w * ac, TriangleFeature::face, 1 - v - w, v, w);
}

// Unit normal of the triangle by the right-hand rule on a -> b -> c.
[[nodiscard]] inline Vec3 triangle_normal(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = cross(b - a, c - a);
  return n * (1.0 / norm(n));
}

struct SphereTriangleContact {
  double overlap = 0;            // [m] radius - distance, > 0
  Vec3 normal;                   // [-] unit, from the closest point to the sphere centre
  TriangleClosestPoint closest;  // where on the triangle, and its weights
};

// Contact of a sphere with a (two-sided) triangle: touching when the closest
// point is nearer than the radius. The normal points from the triangle to the
// centre (the direction in which the triangle pushes the sphere); the contact
// kernel's convention "from the sphere into the wall" is its opposite. In the
// face region that direction is the face normal (a -> b -> c right-hand rule)
// on the centre's side, taken from the face itself: normalising p - q would
// give a direction of rounding noise for a centre on or within rounding of the
// face. A centre in the face's plane gets the a -> b -> c normal (within
// rounding of the plane: either side). The membrane's contacts are one-sided
// (Membrane::find_contacts); this function is the two-sided primitive.
[[nodiscard]] inline std::optional<SphereTriangleContact> sphere_triangle_contact(
    const Vec3& centre, double radius, const Vec3& a, const Vec3& b, const Vec3& c) {
  const TriangleClosestPoint q = closest_point_on_triangle(centre, a, b, c);
  if (q.distance_squared >= radius * radius) {
    return std::nullopt;
  }
  const double distance = std::sqrt(q.distance_squared);
  Vec3 normal;
  if (q.feature == TriangleFeature::face || distance == 0) {
    normal = triangle_normal(a, b, c);
    if (dot(centre - q.point, normal) < 0) {
      normal = -normal;
    }
  } else {
    normal = (centre - q.point) * (1.0 / distance);
  }
  return SphereTriangleContact{radius - distance, normal, q};
}

}  // namespace crushdem::geometry
