#pragma once
// The contact forces of the current state, and the average stress tensors
// built on them (DESIGN.md sections 3-4; docs/triaxial.md, "Contact forces and
// average stresses").
//
// contact_forces() lists every force the last step applied to the elements
// (spheres and clumps' sub-spheres): touching pairs, touching wall entries and
// membrane loads. Pair forces are not stored by the engine, so they are
// re-evaluated with the kernel of the simulation's contact law on a scratch
// copy of each touching pair (its spring copied, dt = 0: the rotation into the
// tangent plane is the identity to rounding, xi += v_t dt adds nothing, so the
// tangential force is F_t = -k_t xi of the stored spring, Coulomb cap
// included), at the velocity the step evaluated it with: the mid-step
// velocity v(n+1/2). A free sphere's stored velocity is v(n+1), so
// v(n+1/2) is recovered by undoing its second half kick (exact without local
// damping; with it, where the sign of v(n+1/2) is ambiguous, the undamped
// inverse, which is off by at most dt alpha |F| / m); a sub-sphere's stored
// velocity is already its body's rigid velocity at mid-step. Only the normal
// dashpot sees that velocity. Wall forces and membrane loads are the engine's
// own stored values. So per element the list sums to the contact part of
// particles().fx, fy, fz of the last step to rounding (its total minus
// gravity, which a free sphere's fx.. also holds).
//
// Contact points [m]: pair, on the line of centres at the middle of the
// overlap, x_i + (r_i - delta / 2) n; wall, the sphere centre minus r times the
// wall's normal; membrane, the facet point at the load's barycentric weights
// on the membrane's current nodes (the servo moved them by v dt after the
// forces were computed).
//
// Average stress, Love-Weber over the bodies (a free sphere, or a clump: its
// sub-spheres' contacts about its centre of mass), COMPRESSION POSITIVE
// (geomechanics sign convention):
//     sigma^b_ij = -(1 / V_b) sum_{c of b} (x^c - x_b)_i f^c_j,   symmetrised,
//     sigma_ij   = -(1 / V)   sum_b sum_{c of b} (x^c - x_b)_i f^c_j
//                = (1 / V) sum_b V_b sigma^b_ij,
// f^c the force on the body at contact c, x_b its centre (of mass), V_b its
// solid volume (4/3 pi r^3, or the clump's union volume), V the volume the
// assembly fills (the cell's V_T). At equilibrium the sum over the bodies
// reduces to the boundary tractions, so sigma equals the platen and membrane
// stresses (tests/experiment/test_contact_forces.cpp checks it).
#include <array>
#include <cstdint>
#include <vector>

#include "crushdem/core/vec3.hpp"

namespace crushdem::engine {
class Simulation;
}
namespace crushdem::contact {
class ContactKernel;
}

namespace crushdem::experiment {

using Matrix3 = std::array<std::array<double, 3>, 3>;  // row-major, [row][column]

// The force of each touching pair on its first sphere, re-evaluated by `kernel`
// on scratch copies of the two spheres with dt = 0 (the springs are copied, so
// no history changes; the engine does not store pair forces). With
// mid_step_velocities, free spheres' velocities are taken back to the half step
// the engine evaluated the forces at (see contact_forces()); without, they are
// used as stored (the diagnostics' mean contact force).
struct TouchingPairForces {
  std::vector<std::size_t> pair;  // index into sim.pair_contacts() of each touching pair
  std::vector<Vec3> force;        // [N] on pair_contacts().i[pair[q]]
};
[[nodiscard]] TouchingPairForces touching_pair_forces(const engine::Simulation& sim,
                                                      const contact::ContactKernel& kernel,
                                                      bool mid_step_velocities);

enum class ContactKind : std::uint8_t { pair, wall, membrane };

struct ContactForce {
  ContactKind kind = ContactKind::pair;
  std::uint32_t i = 0;  // element slot (ParticleStore) the force acts on
  // pair: the other element's slot (i < j); wall: the wall's index in
  // settings().walls; membrane: the facet index.
  std::uint32_t j = 0;
  Vec3 point;  // contact point [m]
  Vec3 force;  // force ON element i [N]; on element j (a pair) it is -force
};

// Every contact force the last step applied, in the order: pairs (candidate
// order), walls (entry order: by slot), membrane loads (by slot). Empty before
// the first step. Throws RuntimeFault if a membrane load matches no sphere (a
// programming error: the loads and the particles are out of step).
[[nodiscard]] std::vector<ContactForce> contact_forces(const engine::Simulation& sim);

// The average stress tensor of the assembly filling `volume` [m^3] (> 0) [Pa],
// compression positive.
[[nodiscard]] Matrix3 sample_stress(const std::vector<ContactForce>& contacts,
                                    const engine::Simulation& sim, double volume);

struct PrincipalStresses {
  std::array<double, 3> values{};    // [Pa] s1 >= s2 >= s3
  std::array<Vec3, 3> directions{};  // [-] unit; directions[k] belongs to values[k]; right-handed
  // q = (1/3) sqrt((s1 - s2)^2 + (s2 - s3)^2 + (s1 - s3)^2) [Pa]
  double octahedral_shear_stress = 0;
};

// Eigen-decomposition of a symmetric stress tensor [Pa].
[[nodiscard]] PrincipalStresses principal_stresses(const Matrix3& stress);

struct BodyStress {
  Matrix3 stress{};             // [Pa] sigma^b, symmetric, compression positive
  PrincipalStresses principal;  // of `stress`
  Vec3 centre;                  // [m] x_b: the sphere's centre or the clump's centre of mass
  double volume = 0;            // [m^3] V_b: solid volume of the body
  std::uint32_t contacts = 0;   // contacts of the body in the list (pairs, walls, membrane)
};

// The average stress of every body, in the order of state::body_index (free
// spheres in slot order, then clumps in clump-slot order). A body without
// contacts has a zero tensor.
[[nodiscard]] std::vector<BodyStress> particle_stress(const std::vector<ContactForce>& contacts,
                                                      const engine::Simulation& sim);

}  // namespace crushdem::experiment
