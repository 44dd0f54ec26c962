#pragma once
// Shape templates: a rigid particle's geometry as a clump of overlapping
// sub-spheres, with the mass properties of their union (DESIGN.md section 3,
// docs/shapes.md). A particle of size d uses template.scaled(d / d_e); files in
// examples/shapes/ are loaded normalised to d_e = 1.
#include <array>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "crushdem/core/vec3.hpp"
#include "crushdem/geometry/mass_properties.hpp"

namespace crushdem::geometry {

// The breakage rule of a shape in a cycle (clump D): the shape is a box
// (dimensions `box`, centred at the template origin, edges along the template
// axes) that splits across axis `split_axis` into two halves, each a fragment
// of shape `next` with the same orientation as the parent's template frame.
struct CycleRule {
  std::string next;    // name of both fragments' shape
  int split_axis = 0;  // 0, 1, 2 = template x, y, z: the axis the cut is perpendicular to
  Vec3 box;            // [m] box edge lengths along the template x, y, z
};

class ShapeTemplate {
 public:
  // Computes the union's properties (closed form for 1-2 sub-spheres, else
  // the quadrature of mass_properties.hpp). spheres: in the template frame [m].
  ShapeTemplate(std::string name, std::vector<SubSphere> spheres,
                std::optional<CycleRule> cycle = {});

  [[nodiscard]] const std::string& name() const { return name_; }
  // The sub-spheres as written, in the template frame [m].
  [[nodiscard]] std::span<const SubSphere> template_spheres() const { return template_spheres_; }
  // The sub-spheres in the principal frame, centred at the centre of mass [m]:
  // what the engine uses (body frame = principal frame).
  [[nodiscard]] std::span<const SubSphere> spheres() const { return body_spheres_; }

  [[nodiscard]] double volume() const { return volume_; }  // [m^3], the union
  [[nodiscard]] double equivalent_diameter() const {
    return equivalent_diameter_;
  }  // [m], (6V/pi)^(1/3)
  [[nodiscard]] const Vec3& centre_of_mass() const {
    return centre_of_mass_;
  }  // [m], template frame
  [[nodiscard]] const Matrix3& inertia() const {
    return inertia_;
  }  // [m^5] per unit density, about the COM, template axes
  // [m^5] per unit density: multiply by the density [kg/m^3] for kg m^2.
  [[nodiscard]] const std::array<double, 3>& principal_moments() const {
    return principal_.moments;
  }
  // Principal axes as unit vectors in the template frame (columns of the
  // rotation body -> template; see principal_frame() for their order).
  [[nodiscard]] const std::array<Vec3, 3>& principal_axes() const { return principal_.axes; }
  // [m] the largest distance from the centre of mass to the union's surface.
  [[nodiscard]] double bounding_radius() const { return bounding_radius_; }
  [[nodiscard]] const std::optional<CycleRule>& cycle() const { return cycle_; }

  // Template-frame point / direction to principal (body) frame.
  [[nodiscard]] Vec3 to_body(const Vec3& template_point) const;
  [[nodiscard]] Vec3 direction_to_body(const Vec3& template_direction) const;

  // The same shape scaled by `factor` (> 0): lengths * factor, volume * factor^3,
  // inertia * factor^5; axes unchanged. No recomputation, so a fragment
  // (factor 2^(-1/3)) has exactly half the volume to rounding.
  [[nodiscard]] ShapeTemplate scaled(double factor) const;
  // scaled(diameter / equivalent_diameter()).
  [[nodiscard]] ShapeTemplate with_equivalent_diameter(double diameter) const;

 private:
  ShapeTemplate() = default;

  std::string name_;
  std::vector<SubSphere> template_spheres_;
  std::vector<SubSphere> body_spheres_;
  double volume_ = 0;
  double equivalent_diameter_ = 0;
  Vec3 centre_of_mass_;
  Matrix3 inertia_ = {};
  PrincipalFrame principal_;
  double bounding_radius_ = 0;
  std::optional<CycleRule> cycle_;
};

// Where the two fragments of a cycle shape go (clump D): each is `next` scaled
// by `scale` (so that its volume is half the parent's), its centre of mass at
// `centre` in the parent's body frame, its body axes rotated by `rotation`
// (fragment body -> parent body, row-major) relative to the parent's.
struct FragmentPlacement {
  Vec3 centre;  // [m], parent body frame
  Matrix3 rotation = {};
};
struct CycleSplit {
  double scale = 1;  // factor applied to `next` as given
  std::array<FragmentPlacement, 2> fragments;
};
// parent.cycle() must be set and name `next`.
[[nodiscard]] CycleSplit cycle_split(const ShapeTemplate& parent, const ShapeTemplate& next);

// Reads a shape file (format: docs/shapes.md) and returns its template
// normalised to d_e = 1. InputError, naming the file:line and the field, for a
// malformed file, no sub-spheres, a radius or coordinate that is not a finite
// positive / finite number, sub-spheres whose overlap graph is disconnected, or
// a sub-sphere wholly inside another.
[[nodiscard]] ShapeTemplate load_shape_template(const std::filesystem::path& path);

// Loads the shape at `path` and follows `next` (file <next>.toml in the same
// folder) until the cycle returns to the first shape; checks that each
// fragment's box is the half of its parent's box. Returns the shapes in cycle
// order, each normalised to d_e = 1.
[[nodiscard]] std::vector<ShapeTemplate> load_shape_cycle(const std::filesystem::path& path);

}  // namespace crushdem::geometry
