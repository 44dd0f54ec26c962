#pragma once
// Clumps: rigid bodies made of overlapping sub-spheres (PFC's clumps, YADE's
// clumps, LIGGGHTS's multisphere). DESIGN.md section 3, docs/clumps.md.
//
// The split of responsibilities:
//   - the sub-spheres are ordinary entries ("elements") of the ParticleStore, so
//     the broad phase, the contact store (history per contact point, keyed by
//     the elements' handles) and the contact kernels work on them unchanged;
//     ParticleStore::clump[e] names the owning clump (sub-spheres of one clump
//     never interact: the engine drops such pairs from the candidate list);
//   - the ClumpStore holds the bodies: centre of mass, velocity, orientation
//     quaternion, angular momentum, mass and principal moments, and each
//     body's members (element handle and body-frame offset). The engine moves
//     the members rigidly with their body and sums their forces into the
//     body's force and torque.
//
// Body frame = the principal frame of the shape template (ShapeTemplate::spheres()),
// origin at the centre of mass; `q` rotates body-frame vectors into the world.
// Units: SI. Masses and moments are real; the integrator divides by the
// inertial ones (density scaling, as for spheres).
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "crushdem/core/quaternion.hpp"
#include "crushdem/core/vec3.hpp"
#include "crushdem/geometry/shape_template.hpp"
#include "crushdem/state/particle_store.hpp"

namespace crushdem::state {

struct ClumpInit {
  std::uint32_t shape = 0;  // index into ClumpStore::shapes
  double diameter = 0;      // equivalent diameter d_e [m], > 0
  double density = 0;       // [kg/m^3], > 0
  Vec3 position;            // centre of mass [m]
  Quaternion orientation;   // body -> world (normalised on add)
  Vec3 velocity;            // [m/s]
  Vec3 angular_velocity;    // world frame [rad/s]
  // Lineage (breakage): the parent clump's id and the splits since the original.
  std::uint64_t parent = std::numeric_limits<std::uint64_t>::max();
  std::uint16_t splits = 0;
};

class ClumpStore {
public:
  // Shapes the bodies refer to (any d_e; a body scales its template to its own
  // diameter).
  std::vector<geometry::ShapeTemplate> shapes;

  // Body state by clump slot.
  std::vector<double> x, y, z;         // centre of mass [m]
  std::vector<double> vx, vy, vz;      // velocity [m/s]
  std::vector<double> qw, qx, qy, qz;  // orientation, body -> world
  std::vector<double> lx, ly, lz;      // angular momentum, world frame, inertial [kg m^2/s]
  std::vector<double> wx, wy, wz;      // angular velocity, world frame [rad/s]
  std::vector<double> fx, fy, fz;      // force of the step [N] (members + gravity)
  std::vector<double> tx, ty, tz;      // torque about the centre of mass [N m]
  std::vector<double> mass;            // real mass [kg]
  std::vector<double> i1, i2, i3;      // real principal moments [kg m^2]
  std::vector<double> inv_inertial_mass;            // [1/kg]
  std::vector<double> ii1, ii2, ii3;                // 1 / inertial principal moments [1/(kg m^2)]
  std::vector<std::uint32_t> shape;    // template index
  std::vector<double> diameter;        // d_e [m]
  std::vector<double> volume;          // exact union volume [m^3]
  std::vector<std::uint64_t> id;       // unique over the run (never reused)
  // Lineage (breakage, docs/breakage.md): id of the clump it was split from
  // (no_parent for an original) and the number of splits since the original.
  static constexpr std::uint64_t no_parent = std::numeric_limits<std::uint64_t>::max();
  std::vector<std::uint64_t> parent;
  std::vector<std::uint16_t> splits;

  // Members: clump c owns members member_begin[c] .. member_begin[c + 1] - 1.
  std::vector<std::uint32_t> member_begin{0};
  std::vector<ParticleHandle> member_handle;
  std::vector<std::uint32_t> member_slot;  // element slot (refresh_member_slots keeps it current)
  std::vector<double> bx, by, bz;          // member centre in the body frame [m]

  [[nodiscard]] std::size_t size() const { return mass.size(); }
  [[nodiscard]] bool empty() const { return mass.empty(); }
  [[nodiscard]] std::size_t member_count() const { return member_handle.size(); }
  [[nodiscard]] Quaternion orientation(std::size_t c) const { return {qw[c], qx[c], qy[c], qz[c]}; }

  // Adds a body and its sub-spheres (as elements of `elements`, placed from the
  // pose, with clump = the new slot). Returns the clump slot.
  std::uint32_t add(const ClumpInit& init, ParticleStore& elements);

  // Removes clump `c` and its elements; the last clump moves into slot c.
  // O(members) for the elements plus O(total members) to close the gap.
  void remove(std::uint32_t c, ParticleStore& elements);

  // Reorders the bodies: new slot s holds old body order[s] (a permutation), with
  // its members (their ranges follow). Ids and lineage move with their body;
  // member_slot and the elements' ParticleStore::clump are brought up to date.
  void permute(const std::vector<std::uint32_t>& order, ParticleStore& elements);

  // member_slot from member_handle (after the elements were permuted or removed).
  void refresh_member_slots(const ParticleStore& elements);

  // Angular velocity from the angular momentum: w = R I^-1 R^T L (inertial
  // moments). Inline: the clump integration calls it for every body and step.
  void update_angular_velocity(std::size_t c) {
    const Quaternion q = orientation(c);
    const Vec3 lb = q.rotate_inverse({lx[c], ly[c], lz[c]});
    const Vec3 w = q.rotate({lb.x * ii1[c], lb.y * ii2[c], lb.z * ii3[c]});
    wx[c] = w.x;
    wy[c] = w.y;
    wz[c] = w.z;
  }
  // Angular momentum from the angular velocity: L = R I R^T w (after the
  // inertial moments changed, e.g. density scaling).
  void update_angular_momentum(std::size_t c);

  // Members' positions and rigid-body velocities from the body's pose
  // (v_e = v + w x r_e, w_e = w).
  void place_members(std::size_t c, ParticleStore& elements) const;

  std::uint64_t next_id = 0;

 private:
  // The member arrays rebuilt for the bodies `order` (old body slots, in their
  // new order; a body left out loses its members): member_begin, handles,
  // slots and body-frame offsets.
  void reorder_members(const std::vector<std::uint32_t>& order);
  // member_slot from the handles, then each member element's clump = its body's slot.
  void relink(ParticleStore& elements);
};

// Distinct contacts between bodies, for the analysis library: each touching
// element pair (i, j) becomes one contact point between the bodies of i and j
// (a free sphere is its own body). body_of_element: body index per element slot.
struct BodyIndex {
  std::vector<std::uint32_t> body_of_element;  // by element slot
  std::size_t bodies = 0;                      // free spheres first, then clumps
};
// Bodies numbered: free spheres in slot order, then clumps in clump-slot order.
BodyIndex body_index(const ParticleStore& elements, const ClumpStore& clumps);

}  // namespace crushdem::state
