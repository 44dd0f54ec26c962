#pragma once
// Diagnostics of a running Simulation for the run's outputs (states.csv,
// summary.json, snapshots) and its runtime checks. Definitions (docs/config.md):
//
//   max_overlap_rel         max over touching contacts of delta / r_min: the
//                           overlap relative to the smaller radius of the pair
//                           (a wall contact: relative to the sphere's radius)
//   unbalanced_force_ratio  PFC's definition: mean |net force| over particles
//                           (contacts + gravity) / mean |contact force| over
//                           touching contacts (pairs and walls); NaN without
//                           contacts. Equilibrium: below about 1e-2 .. 1e-3.
//   coordination            touching pair contacts per particle (walls excluded)
//   state_hash              FNV-1a of the handle keys and the bit patterns of
//                           positions, velocities and angular velocities, in
//                           slot order: equal iff the trajectories are identical
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "crushdem/core/vec3.hpp"

namespace crushdem::contact {
class ContactKernel;
}
namespace crushdem::engine {
class Simulation;
}
namespace crushdem::state {
class ParticleStore;
}

namespace crushdem::experiment {

struct BodyLoad;  // experiment/crushing.hpp

struct StateDiagnostics {
  double kinetic_energy = 0;          // translational + rotational [J]
  std::size_t contacts = 0;           // touching pair contacts
  std::size_t wall_contacts = 0;      // touching sphere-wall contacts
  double max_overlap_rel = 0;         // [-]
  double mean_unbalanced_force = 0;   // [N]
  double mean_contact_force = 0;      // [N]
  double unbalanced_force_ratio = 0;  // [-], NaN without contacts
  std::vector<Vec3> wall_forces;      // force of the spheres on each wall [N]
};

// The axis-aligned box a particle centre must stay in: the initial extent of
// the centres (at least the largest diameter), `factor` times as large, same
// centre, as a cube.
struct EscapeBox {
  Vec3 lo, hi;  // [m]
};
EscapeBox make_escape_box(const state::ParticleStore& particles, double factor);

class Diagnostics {
 public:
  explicit Diagnostics(const engine::Simulation& sim);
  ~Diagnostics();
  Diagnostics(const Diagnostics&) = delete;
  Diagnostics& operator=(const Diagnostics&) = delete;

  // Contact forces are re-evaluated with dt = 0 on scratch copies of the
  // touching pairs (the engine does not store them): no history is touched.
  [[nodiscard]] StateDiagnostics measure(const engine::Simulation& sim) const;

 private:
  std::unique_ptr<contact::ContactKernel> kernel_;
};

[[nodiscard]] std::vector<std::int64_t> coordination(const engine::Simulation& sim);

// Kinetic energy [J] (real masses, translation and rotation) of the free
// spheres touching no other sphere and no wall: rattlers, e.g. a fragment
// thrown into a void. Local damping is proportional to the force, so a body in
// free flight or spinning alone keeps its energy for ever; the triaxial
// driver's equilibrium test leaves it out (else one such fragment holds a stage
// out of equilibrium for good). Membrane contacts are not counted (a sphere
// touching only the membrane is a rattler here).
[[nodiscard]] double rattler_kinetic_energy(const engine::Simulation& sim);
[[nodiscard]] std::uint64_t state_hash(const state::ParticleStore& particles);

// A snapshot of the particles for ParaView (VTU of points: radius, velocity,
// angular_velocity, id, coordination; with clumps also body, d_e, orientation;
// then splits and the body's z_smaller, z_bigger and smallest (Z_sm <= Z_bg)
// from the touching pair contacts).
// coordination_override: per-slot values to write instead (the initial state's,
// counted from overlaps before the first step). loads: the bodies' loads as
// the breakage check sees them (body_loads of this state, body_index order), also
// written: mean_stress and q [Pa], strength [Pa] and q_over_strength.
void write_particle_vtu(const std::filesystem::path& path, const engine::Simulation& sim,
                        const std::vector<std::int64_t>* coordination_override = nullptr,
                        const std::vector<BodyLoad>* loads = nullptr);

// Throws RuntimeFault naming the particle, the step and the time if some
// position, velocity or force is not finite or a centre has left `box`.
void check_state(const engine::Simulation& sim, const EscapeBox& box);

}  // namespace crushdem::experiment
