#include "crushdem/breakage/splitting.hpp"

#include <cassert>
#include <cmath>
#include <numbers>
#include <string>

#include "crushdem/core/error.hpp"

namespace crushdem::breakage {

namespace {

// A rigid body for the balance sums: real mass, principal moments about the
// body axes, body -> world rotation.
struct RigidBody {
  double mass = 0;                     // [kg]
  std::array<double, 3> moments = {};  // [kg m^2], principal, body axes
  Quaternion orientation;              // body -> world
  Vec3 position;                       // centre of mass [m]
  Vec3 velocity;                       // [m/s]
  Vec3 angular_velocity;               // world frame [rad/s]
};

// I w in the world frame: R diag(I) R^T w.
Vec3 spin_angular_momentum(const RigidBody& b) {
  const Vec3 wb = b.orientation.rotate_inverse(b.angular_velocity);
  return b.orientation.rotate({b.moments[0] * wb.x, b.moments[1] * wb.y, b.moments[2] * wb.z});
}

void add_to_balance(const RigidBody& b, const Vec3& reference, double& mass, Vec3& momentum,
                    Vec3& angular_momentum, double& kinetic_energy) {
  const Vec3 p = b.mass * b.velocity;
  const Vec3 spin = spin_angular_momentum(b);
  mass += b.mass;
  momentum += p;
  angular_momentum += cross(b.position - reference, p) + spin;
  kinetic_energy += 0.5 * dot(p, b.velocity) + 0.5 * dot(spin, b.angular_velocity);
}

SplitBalance balance_of(const RigidBody& parent, const std::array<RigidBody, 2>& fragments) {
  SplitBalance s;
  add_to_balance(parent, parent.position, s.mass_before, s.momentum_before,
                 s.angular_momentum_before, s.kinetic_energy_before);
  for (const auto& f : fragments) {
    add_to_balance(f, parent.position, s.mass_after, s.momentum_after, s.angular_momentum_after,
                   s.kinetic_energy_after);
  }
  return s;
}

Vec3 unit(const Vec3& n) {
  const double length = norm(n);
  assert(length > 0 && std::isfinite(length));
  return n * (1.0 / length);
}

RigidBody sphere_body(const Vec3& position, const Vec3& velocity, const Vec3& angular_velocity,
                      double radius, double density) {
  const double mass = density * (4.0 / 3.0) * std::numbers::pi * radius * radius * radius;
  const double moment = 0.4 * mass * radius * radius;
  return {mass, {moment, moment, moment}, Quaternion{}, position, velocity, angular_velocity};
}

RigidBody clump_body(std::span<const geometry::ShapeTemplate> shapes,
                     const state::ClumpInit& init) {
  const auto& shape = shapes[init.shape];
  const double scale = init.diameter / shape.equivalent_diameter();
  const double s5 = scale * scale * scale * scale * scale;
  const auto& pm = shape.principal_moments();
  return {init.density * shape.volume() * scale * scale * scale,
          {init.density * pm[0] * s5, init.density * pm[1] * s5, init.density * pm[2] * s5},
          init.orientation.normalized(),
          init.position,
          init.velocity,
          init.angular_velocity};
}

std::uint32_t shape_index(std::span<const geometry::ShapeTemplate> shapes,
                          const std::string& name) {
  for (std::size_t i = 0; i < shapes.size(); ++i) {
    if (shapes[i].name() == name) {
      return static_cast<std::uint32_t>(i);
    }
  }
  throw InputError("clump shapes", "next", name,
                   "the name of a loaded shape (load the whole breakage cycle)");
}

}  // namespace

SphereSplit split_sphere(const SphereParent& parent, const Vec3& minor_direction) {
  assert(parent.radius > 0 && parent.density > 0);
  const Vec3 n = unit(minor_direction);
  SphereSplit split;
  const double rf = parent.radius * fragment_size_ratio;
  split.offset = parent.radius - rf;
  split.overlap = 2 * rf - 2 * split.offset;
  // The two offsets are exact negatives of each other, so are w x d and the
  // two velocity increments: sum m_f v_f = m v to rounding.
  const Vec3 d = n * split.offset;
  const std::array<Vec3, 2> offsets = {d, -d};
  std::array<RigidBody, 2> bodies;
  for (int k = 0; k < 2; ++k) {
    const Vec3 x = parent.position + offsets[k];
    const Vec3 v = parent.velocity + cross(parent.angular_velocity, offsets[k]);
    const Vec3& w = parent.angular_velocity;
    split.fragments[k] = {x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z, rf, parent.density};
    bodies[k] = sphere_body(x, v, w, rf, parent.density);
  }
  split.balance = balance_of(sphere_body(parent.position, parent.velocity, parent.angular_velocity,
                                         parent.radius, parent.density),
                             bodies);
  return split;
}

ClumpSplit split_clump(std::span<const geometry::ShapeTemplate> shapes,
                       const state::ClumpInit& parent, const Vec3& minor_direction) {
  assert(parent.shape < shapes.size() && parent.diameter > 0 && parent.density > 0);
  const auto& shape = shapes[parent.shape];
  const Quaternion q = parent.orientation.normalized();
  const double scale = parent.diameter / shape.equivalent_diameter();
  ClumpSplit split;
  std::array<Vec3, 2> offsets;
  for (auto& f : split.fragments) {
    f = parent;
    f.orientation = q;
  }
  if (const auto& rule = shape.cycle()) {
    // Clump D: the halves of the parent's box, shape and rotation from the cycle.
    const std::uint32_t next = shape_index(shapes, rule->next);
    const auto& next_shape = shapes[next];
    const geometry::CycleSplit cycle = geometry::cycle_split(shape, next_shape);
    for (int k = 0; k < 2; ++k) {
      offsets[k] = q.rotate(cycle.fragments[k].centre * scale);
      auto& f = split.fragments[k];
      f.shape = next;
      // next's d_e x cycle scale is its d_e at the parent template's scale.
      f.diameter = next_shape.equivalent_diameter() * cycle.scale * scale;
      f.orientation = (q * quaternion_from_matrix(cycle.fragments[k].rotation)).normalized();
    }
  } else {
    // Same shape, same orientation, half volume; a = R (1 - 2^(-1/3)) keeps
    // each child's bounding sphere inside the parent's.
    const double bounding = shape.bounding_radius() * scale;
    const Vec3 d = unit(minor_direction) * (bounding * (1.0 - fragment_size_ratio));
    offsets = {d, -d};
    for (auto& f : split.fragments) {
      f.diameter = parent.diameter * fragment_size_ratio;
    }
  }
  split.offset = offsets[0];
  std::array<RigidBody, 2> bodies;
  for (int k = 0; k < 2; ++k) {
    auto& f = split.fragments[k];
    f.position = parent.position + offsets[k];
    f.velocity = parent.velocity + cross(parent.angular_velocity, offsets[k]);
    f.angular_velocity = parent.angular_velocity;
    bodies[k] = clump_body(shapes, f);
  }
  split.balance = balance_of(clump_body(shapes, parent), bodies);
  return split;
}

state::ClumpInit clump_parent(const state::ClumpStore& clumps, std::size_t c) {
  assert(c < clumps.size());
  state::ClumpInit init;
  init.shape = clumps.shape[c];
  init.diameter = clumps.diameter[c];
  init.density = clumps.mass[c] / clumps.volume[c];
  init.position = {clumps.x[c], clumps.y[c], clumps.z[c]};
  init.orientation = clumps.orientation(c);
  init.velocity = {clumps.vx[c], clumps.vy[c], clumps.vz[c]};
  init.angular_velocity = {clumps.wx[c], clumps.wy[c], clumps.wz[c]};
  return init;
}

}  // namespace crushdem::breakage
