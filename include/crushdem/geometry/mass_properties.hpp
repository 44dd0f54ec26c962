#pragma once
// Mass properties of a union of overlapping spheres (a clump), per unit density.
//
// The union's volume, centre of mass and inertia tensor are exact (closed form)
// for one sphere and for two spheres, and computed by a quadrature with a stated,
// tested error bound for three or more (the method and its bound are described
// at the top of src/geometry/mass_properties.cpp and in docs/shapes.md).
#include <array>
#include <span>

#include "crushdem/core/vec3.hpp"

namespace crushdem::geometry {

struct SubSphere {
  Vec3 centre;        // [m] in the frame the shape is written in
  double radius = 0;  // [m], > 0
};

// A 3x3 matrix, row-major: m[row][column].
using Matrix3 = std::array<std::array<double, 3>, 3>;

struct MassProperties {
  double volume = 0;     // [m^3] of the union (overlaps counted once)
  Vec3 centre_of_mass;   // [m] in the input frame
  Matrix3 inertia = {};  // [m^5] inertia per unit density about the centre of mass,
                         // I = integral of (|r|^2 1 - r r^T) dV, input-frame axes
};

enum class MassMethod {
  automatic,    // closed form for 1 or 2 spheres, numerical for 3 or more
  closed_form,  // 1 or 2 spheres only (asserts otherwise)
  numerical,    // the quadrature, for any number of spheres (used to test it)
};

struct QuadratureSettings {
  // Gauss-Legendre nodes on each z-interval between consecutive breakpoints
  // (see mass_properties.cpp). The default meets the documented bound with a
  // wide margin; raise it only to study convergence.
  int nodes_per_interval = 24;
  // Each breakpoint interval is cut into this many equal pieces, each with its
  // own Gauss-Legendre rule (a second way to refine, for convergence tests).
  int pieces_per_interval = 1;
};

// The documented bound on the numerical method with default settings: the
// relative error of the volume, of the centre of mass (relative to the
// equivalent diameter) and of the inertia tensor (relative to its largest
// principal moment). Tested in tests/geometry/test_mass_properties.cpp.
inline constexpr double kNumericalRelativeErrorBound = 1e-9;

[[nodiscard]] MassProperties union_mass_properties(std::span<const SubSphere> spheres,
                                                   MassMethod method = MassMethod::automatic,
                                                   const QuadratureSettings& settings = {});

// Principal moments and axes of a symmetric inertia tensor.
// axes[k] is the k-th principal axis (a unit vector in the input frame) and
// moments[k] the moment about it; the axes form a right-handed frame, i.e. the
// rotation matrix R with columns axes[0..2] maps principal to input coordinates.
// The moments are NOT sorted: the axes are ordered and signed to lie as close as
// possible to the input x, y, z axes, and within a degenerate eigenspace (an
// axisymmetric or cubic shape) they are taken from the input axes, so a shape
// written along its symmetry axes keeps its frame (rotation = identity).
struct PrincipalFrame {
  std::array<double, 3> moments = {};  // [m^5] per unit density (or whatever the input's unit)
  std::array<Vec3, 3> axes = {};       // unit vectors in the input frame
};

[[nodiscard]] PrincipalFrame principal_frame(const Matrix3& inertia);

}  // namespace crushdem::geometry
