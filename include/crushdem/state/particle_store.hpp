#pragma once
// The particle store: hot state as structure-of-arrays indexed by *slot*, and
// stable handles that survive adding and removing particles (breakage does both).
//
// Slots are dense (0 .. size()-1, no holes) so every kernel is a plain loop;
// removing a particle moves the last slot into the hole. A ParticleHandle is
// (index, generation): the index names an entry of the id -> slot map, the
// generation is bumped each time that index is recycled, so a stale handle is
// detected instead of silently naming another particle (STYLE.md point 4).
//
// Units: SI. Masses are *real* masses; the integrator divides by the inertial
// masses, which equal the real ones unless density scaling is on.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

namespace crushdem::state {

struct ParticleHandle {
  static constexpr std::uint32_t invalid_index = std::numeric_limits<std::uint32_t>::max();
  std::uint32_t index = invalid_index;
  std::uint32_t generation = 0;

  [[nodiscard]] constexpr bool valid() const { return index != invalid_index; }
  // A single 64-bit key (generation in the high half): unique over the whole run.
  [[nodiscard]] constexpr std::uint64_t key() const {
    return static_cast<std::uint64_t>(generation) << 32 | index;
  }
  // The handle of a key() (records that outlive slots keep keys: contact
  // history, fragment releases).
  [[nodiscard]] static constexpr ParticleHandle from_key(std::uint64_t key) {
    return {static_cast<std::uint32_t>(key & 0xffffffffu), static_cast<std::uint32_t>(key >> 32)};
  }
  friend constexpr bool operator==(const ParticleHandle&, const ParticleHandle&) = default;
};

struct SphereInit {
  double x = 0, y = 0, z = 0;     // centre [m]
  double vx = 0, vy = 0, vz = 0;  // velocity [m/s]
  double wx = 0, wy = 0, wz = 0;  // angular velocity [rad/s]
  double radius = 0;              // [m], > 0
  double density = 0;             // [kg/m^3], > 0
  // Lineage (breakage): the parent's id (ParticleHandle::key of a free sphere)
  // and the number of splits since the original particle.
  std::uint64_t parent = std::numeric_limits<std::uint64_t>::max();
  std::uint16_t splits = 0;
};

class ParticleStore {
public:
  // Hot state by slot.
  std::vector<double> x, y, z;        // position [m]
  std::vector<double> vx, vy, vz;     // velocity [m/s]
  std::vector<double> wx, wy, wz;     // angular velocity [rad/s]
  std::vector<double> fx, fy, fz;     // force of the current step [N]
  std::vector<double> tx, ty, tz;     // torque of the current step [N m]
  std::vector<double> radius;         // [m]
  std::vector<double> mass;           // real mass [kg]
  std::vector<double> moment;         // real moment of inertia 2/5 m r^2 [kg m^2]
  std::vector<double> inv_inertial_mass;    // 1 / inertial mass [1/kg] (density scaling)
  std::vector<double> inv_inertial_moment;  // 1 / inertial moment [1/(kg m^2)]
  std::vector<ParticleHandle> handle;       // handle of the particle in each slot
  // Clump slot owning this sphere (a sub-sphere of a rigid clump, moved by its
  // body: see clump_store.hpp), or no_clump for a free sphere.
  static constexpr std::uint32_t no_clump = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> clump;
  // Lineage of a free sphere (breakage, docs/breakage.md): the id of the
  // sphere it was split from (no_parent for an original) and how many splits
  // separate it from its original particle. Sub-spheres keep the defaults (a
  // clump's lineage is the ClumpStore's).
  static constexpr std::uint64_t no_parent = std::numeric_limits<std::uint64_t>::max();
  std::vector<std::uint64_t> parent;
  std::vector<std::uint16_t> splits;

  [[nodiscard]] std::size_t size() const { return radius.size(); }
  [[nodiscard]] bool empty() const { return radius.empty(); }

  ParticleHandle add(const SphereInit& init);
  // Removes the particle; the last slot moves into its place (returns that
  // particle's old slot, or nullopt if nothing moved).
  std::optional<std::uint32_t> remove(ParticleHandle h);
  // Puts a new particle into `slot` in place of the one there (breakage: a
  // fragment takes its parent's slot, so no other slot moves). The old handle
  // dies and the new particle gets a new one (a run-unique key); forces are
  // zeroed, the clump owner is no_clump. Returns the new handle.
  ParticleHandle replace(std::uint32_t slot, const SphereInit& init);

  [[nodiscard]] bool alive(ParticleHandle h) const;
  // Slot of a live handle, nullopt for a stale or invalid one.
  [[nodiscard]] std::optional<std::uint32_t> slot_of(ParticleHandle h) const;

  void clear_forces();

  // Reorders the slots: new slot s holds the particle of old slot order[s]
  // (order is a permutation). Handles stay valid; used to keep slots in spatial
  // order so that neighbours sit close in memory.
  void permute(const std::vector<std::uint32_t>& order);

  // Raw access for checkpoints: the id map and its free list.
  struct IdMap {
    std::vector<std::uint32_t> slot_of_index;  // invalid_index when free
    std::vector<std::uint32_t> generation_of_index;
    std::vector<std::uint32_t> free_indices;
  };
  [[nodiscard]] const IdMap& id_map() const { return ids_; }
  void restore_id_map(IdMap ids) { ids_ = std::move(ids); }

private:
  ParticleHandle new_handle(std::uint32_t slot);
  IdMap ids_;
};

}  // namespace crushdem::state
