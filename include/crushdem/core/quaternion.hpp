#pragma once
// Unit quaternions for the orientation of rigid bodies (clumps).
//
// q = (w, x, y, z) with w the scalar part; a body's orientation q rotates
// body-frame vectors into the world frame: v_world = q.rotate(v_body). The
// product a * b applies b first, then a (Hamilton convention, as Eigen).
#include <cmath>

#include "crushdem/core/vec3.hpp"

namespace crushdem {

struct Quaternion {
  double w = 1;
  double x = 0;
  double y = 0;
  double z = 0;

  // Rotation by `angle` [rad] about the unit vector `axis`.
  static Quaternion from_axis_angle(const Vec3& axis, double angle) {
    const double s = std::sin(0.5 * angle);
    return {std::cos(0.5 * angle), s * axis.x, s * axis.y, s * axis.z};
  }

  [[nodiscard]] double norm() const { return std::sqrt(w * w + x * x + y * y + z * z); }
  [[nodiscard]] Quaternion normalized() const {
    const double inv = 1.0 / norm();
    return {w * inv, x * inv, y * inv, z * inv};
  }
  [[nodiscard]] constexpr Quaternion conjugate() const { return {w, -x, -y, -z}; }

  // v_world = R(q) v (q must be of unit length).
  [[nodiscard]] constexpr Vec3 rotate(const Vec3& v) const {
    // v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    const Vec3 u{x, y, z};
    const Vec3 t = 2.0 * cross(u, v);
    return v + w * t + cross(u, t);
  }
  // v_body = R(q)^T v.
  [[nodiscard]] constexpr Vec3 rotate_inverse(const Vec3& v) const {
    return conjugate().rotate(v);
  }
};

constexpr Quaternion operator*(const Quaternion& a, const Quaternion& b) {
  return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
          a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
          a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
          a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}

// The quaternion of a rotation matrix (row-major, orthonormal, det +1).
// Shepperd's method: the branch on the largest diagonal term keeps it accurate.
template <class Matrix>
Quaternion quaternion_from_matrix(const Matrix& m) {
  const double trace = m[0][0] + m[1][1] + m[2][2];
  Quaternion q;
  if (trace > 0) {
    const double s = 2 * std::sqrt(1 + trace);
    q = {0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s};
  } else if (m[0][0] > m[1][1] && m[0][0] > m[2][2]) {
    const double s = 2 * std::sqrt(1 + m[0][0] - m[1][1] - m[2][2]);
    q = {(m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s};
  } else if (m[1][1] > m[2][2]) {
    const double s = 2 * std::sqrt(1 + m[1][1] - m[0][0] - m[2][2]);
    q = {(m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s};
  } else {
    const double s = 2 * std::sqrt(1 + m[2][2] - m[0][0] - m[1][1]);
    q = {(m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s};
  }
  return q.normalized();
}

}  // namespace crushdem
