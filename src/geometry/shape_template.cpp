#include "crushdem/geometry/shape_template.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>
#include <utility>

namespace crushdem::geometry {

ShapeTemplate::ShapeTemplate(std::string name, std::vector<SubSphere> spheres,
                             std::optional<CycleRule> cycle)
    : name_(std::move(name)), template_spheres_(std::move(spheres)), cycle_(std::move(cycle)) {
  assert(!template_spheres_.empty());
  const MassProperties mass = union_mass_properties(template_spheres_);
  volume_ = mass.volume;
  equivalent_diameter_ = std::cbrt(6.0 * volume_ / std::numbers::pi);
  centre_of_mass_ = mass.centre_of_mass;
  inertia_ = mass.inertia;
  principal_ = principal_frame(inertia_);
  body_spheres_.reserve(template_spheres_.size());
  for (const auto& s : template_spheres_) {
    const SubSphere body{to_body(s.centre), s.radius};
    bounding_radius_ = std::max(bounding_radius_, norm(body.centre) + body.radius);
    body_spheres_.push_back(body);
  }
}

Vec3 ShapeTemplate::direction_to_body(const Vec3& v) const {
  return {dot(principal_.axes[0], v), dot(principal_.axes[1], v), dot(principal_.axes[2], v)};
}

Vec3 ShapeTemplate::to_body(const Vec3& template_point) const {
  return direction_to_body(template_point - centre_of_mass_);
}

ShapeTemplate ShapeTemplate::scaled(double factor) const {
  assert(factor > 0);
  ShapeTemplate out = *this;
  for (auto& s : out.template_spheres_) {
    s = {s.centre * factor, s.radius * factor};
  }
  for (auto& s : out.body_spheres_) {
    s = {s.centre * factor, s.radius * factor};
  }
  const double f3 = factor * factor * factor;
  const double f5 = f3 * factor * factor;
  out.volume_ = volume_ * f3;
  out.equivalent_diameter_ = equivalent_diameter_ * factor;
  out.centre_of_mass_ = centre_of_mass_ * factor;
  for (auto& row : out.inertia_) {
    for (double& v : row) {
      v *= f5;
    }
  }
  for (double& m : out.principal_.moments) {
    m *= f5;
  }
  out.bounding_radius_ = bounding_radius_ * factor;
  if (out.cycle_) {
    out.cycle_->box = out.cycle_->box * factor;
  }
  return out;
}

ShapeTemplate ShapeTemplate::with_equivalent_diameter(double diameter) const {
  return scaled(diameter / equivalent_diameter_);
}

CycleSplit cycle_split(const ShapeTemplate& parent, const ShapeTemplate& next) {
  assert(parent.cycle() && parent.cycle()->next == next.name());
  const CycleRule& rule = *parent.cycle();
  CycleSplit split;
  split.scale = std::cbrt(parent.volume() / (2.0 * next.volume()));
  const double length =
      rule.split_axis == 0 ? rule.box.x : (rule.split_axis == 1 ? rule.box.y : rule.box.z);
  const Vec3 axis{rule.split_axis == 0 ? 1.0 : 0.0, rule.split_axis == 1 ? 1.0 : 0.0,
                  rule.split_axis == 2 ? 1.0 : 0.0};
  const auto& pa = parent.principal_axes();
  const auto& na = next.principal_axes();
  Matrix3 rotation{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      rotation[i][j] = dot(pa[i], na[j]);
    }
  }
  for (int k = 0; k < 2; ++k) {
    // The fragment's template origin (its box centre) sits at the half-box centre.
    const Vec3 half_centre = axis * ((k == 0 ? -0.25 : 0.25) * length);
    split.fragments[k] = {parent.to_body(half_centre + next.centre_of_mass() * split.scale),
                          rotation};
  }
  return split;
}

}  // namespace crushdem::geometry
