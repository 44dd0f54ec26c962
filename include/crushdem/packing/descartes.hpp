#pragma once
// Curvature-centre coordinates and the 3D Descartes (Soddy-Gosset) reflection.
//
// A sphere of radius r and centre c is stored as (k, k c) with signed curvature
// k = 1/r (negative for the enclosing sphere, whose interior is the packing).
// Five mutually tangent spheres in 3D form a Descartes configuration:
//     (sum k_i)^2 = 3 sum k_i^2 .
// Solving that quadratic for k_i with the other four fixed gives two roots whose
// sum is  k_i + k_i' = sum_{j != i} k_j  (the general n-dimensional form is
// 2/(n-1) times the sum; n = 3 gives factor 1), and the same linear relation
// holds for the curvature-weighted centres k c (Lagarias, Mallows & Wilks 2002,
// "Beyond the Descartes circle theorem"). So the *other* sphere tangent to four
// mutually tangent spheres a, b, c, d, given one such sphere e, is
//     s = a + b + c + d - e      (componentwise on (k, kx, ky, kz)).
//
// In 3D, reflections S_i and S_j in two different slots satisfy (S_i S_j)^3 = 1:
// the six spheres tangent to the three fixed ones form a closed Soddy hexlet.
// That is why spheres born in different branches of the reflection tree touch,
// and why the same sphere is reached by different words.
#include <array>
#include <cmath>

namespace crushdem::packing {

struct DescartesSphere {
  double k = 0;   // signed curvature 1/r [1/length]; < 0 for an enclosing sphere
  double kx = 0;  // k * centre x
  double ky = 0;
  double kz = 0;

  [[nodiscard]] double radius() const { return 1.0 / std::abs(k); }
  [[nodiscard]] double x() const { return kx / k; }
  [[nodiscard]] double y() const { return ky / k; }
  [[nodiscard]] double z() const { return kz / k; }
};

// s = a + b + c + d - e: the second sphere tangent to a, b, c, d.
[[nodiscard]] inline DescartesSphere reflect(const DescartesSphere& a, const DescartesSphere& b,
                                             const DescartesSphere& c, const DescartesSphere& d,
                                             const DescartesSphere& e) {
  return {a.k + b.k + c.k + d.k - e.k, a.kx + b.kx + c.kx + d.kx - e.kx,
          a.ky + b.ky + c.ky + d.ky - e.ky, a.kz + b.kz + c.kz + d.kz - e.kz};
}

// The paper's start: four unit spheres at the vertices of a regular tetrahedron
// of edge 2 centred on the origin, (+-1,+-1,+-1)/sqrt(2) with an even number of
// minus signs, and their enclosing sphere of radius 1 + sqrt(3/2) = 2.2247...,
// curvature 2 - sqrt(6). Index 0 is the enclosing sphere, 1..4 the unit spheres.
[[nodiscard]] inline std::array<DescartesSphere, 5> initial_configuration() {
  const double h = 1.0 / std::sqrt(2.0);
  return {{{2.0 - std::sqrt(6.0), 0.0, 0.0, 0.0},
           {1.0, h, h, h},
           {1.0, h, -h, -h},
           {1.0, -h, h, -h},
           {1.0, -h, -h, h}}};
}

}  // namespace crushdem::packing
