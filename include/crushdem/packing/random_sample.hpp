#pragma once
// Random samples of rigid particles (spheres and clumps of sub-spheres): random
// positions and orientations without overlap, inside a box or a vertical
// cylinder (docs/samples.md).
//
// Random sequential addition (RSA): the bodies' shapes and diameters are drawn
// first and sorted by decreasing diameter; each body is then tried at a
// uniformly random centre of mass in the region shrunk by its bounding radius
// (WallFit::any_orientation: every orientation fits, so orientation and
// position are independent) or by a lower bound of its distance to any tangent
// plane (WallFit::sub_spheres: bodies may lie against the walls), with a
// uniformly random orientation on SO(3) (Shoemake 1992, from 3 uniforms), and
// kept if every sub-sphere is inside the region and none comes closer than
// the minimum gap to a sub-sphere of an already placed body. Candidates are
// checked against a uniform grid of sub-sphere centres whose cell is the
// largest interaction distance, so an attempt costs O(1) and a sample of N
// bodies O(N) attempts away from jamming.
//
// Deterministic: std::mt19937_64 (fully specified by the standard) and our own
// conversion of its bits to doubles, so a seed gives the same sample,
// bit for bit, with any standard library.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "crushdem/core/quaternion.hpp"
#include "crushdem/core/vec3.hpp"
#include "crushdem/geometry/mass_properties.hpp"

namespace crushdem::geometry {
class ShapeTemplate;
}

namespace crushdem::packing {

// An axis-aligned box [lo, hi] [m].
struct BoxRegion {
  Vec3 lo;  // [m]
  Vec3 hi;  // [m], > lo on every axis
};

// A cylinder with its axis along z [m].
struct CylinderRegion {
  double centre_x = 0;  // [m] axis position
  double centre_y = 0;  // [m]
  double radius = 0;    // [m], > 0
  double z_lo = 0;      // [m] bottom
  double z_hi = 0;      // [m] top, > z_lo
};

using SampleRegion = std::variant<BoxRegion, CylinderRegion>;

// One placed rigid body.
struct PlacedBody {
  std::uint32_t shape = 0;  // index into the templates given to random_sample
  double diameter = 0;      // [m] equivalent diameter d_e
  Vec3 position;            // [m] centre of mass, world frame
  // Rotates the template's body frame (ShapeTemplate::spheres(): principal
  // frame centred at the centre of mass) into the world frame.
  Quaternion orientation;
};

// How close to the walls a body's centre of mass may be drawn.
enum class WallFit {
  // At least the body's bounding radius: every orientation fits, orientations
  // are exactly uniform everywhere, but a layer of about the bounding radius
  // minus the sub-sphere radius next to the walls gets no sub-sphere centres,
  // which lowers the solid fraction a small region can reach.
  any_orientation,
  // Wherever its sub-spheres fit: near a wall only orientations that fit are
  // kept (elongated bodies there tend to lie along the wall, as they would
  // against a real wall), so a small region reaches a higher solid fraction.
  sub_spheres,
};

struct RandomSampleSettings {
  SampleRegion region = BoxRegion{};  // every sub-sphere lies fully inside it
  std::size_t count = 0;              // number of bodies, > 0
  double d_min = 0;                   // [m] equivalent diameters uniform in [d_min, d_max];
  double d_max = 0;                   // [m] d_min = d_max: monodisperse
  // Number fraction (probability) of each template, any positive scale, one per
  // template; empty: every body has the first template.
  std::vector<double> shape_fractions;
  // Minimum surface gap between sub-spheres of different bodies, as a fraction
  // of the smaller sub-sphere radius [-], >= 0 (0: touching is allowed).
  double min_gap_fraction = 0;
  std::uint64_t seed = 1;
  // Consecutive failed tries of one body after which the sample is refused.
  std::size_t max_attempts_per_body = 10000;
  WallFit wall_fit = WallFit::any_orientation;
};

// Places settings.count bodies (in order of decreasing diameter; draw order for
// equal diameters). templates: as load_shape_template returns them (d_e = 1); a
// body of diameter d uses the template scaled by d / d_e. source: the config
// (file) named in errors.
// InputError (keys sample.*, docs/samples.md), before any placement, for: no
// templates, count 0, d_min <= 0 or d_max < d_min, shape fractions negative, of
// the wrong length or all zero, a negative gap, max_attempts_per_body 0, an
// empty or inverted region, a body of diameter d_max that does not fit the
// region, or a drawn solid volume above the region's volume. InputError naming
// sample.count when a body cannot be placed in max_attempts_per_body tries
// (region too small / sample too dense): the message gives the number placed
// and the solid fraction reached.
[[nodiscard]] std::vector<PlacedBody> random_sample(
    const std::vector<geometry::ShapeTemplate>& templates, const RandomSampleSettings& settings,
    const std::string& source);

// [m^3] the region's volume.
[[nodiscard]] double region_volume(const SampleRegion& region);
// [m^3] the bodies' solid volume: sum of template volume * (d / d_e)^3.
[[nodiscard]] double solid_volume(const std::vector<geometry::ShapeTemplate>& templates,
                                  std::span<const PlacedBody> bodies);
// [-] solid_volume / region_volume.
[[nodiscard]] double solid_fraction(const std::vector<geometry::ShapeTemplate>& templates,
                                    std::span<const PlacedBody> bodies, const SampleRegion& region);

// The body's sub-spheres in the world frame [m] (centre and radius).
[[nodiscard]] std::vector<geometry::SubSphere> world_spheres(const geometry::ShapeTemplate& shape,
                                                             const PlacedBody& body);

}  // namespace crushdem::packing
