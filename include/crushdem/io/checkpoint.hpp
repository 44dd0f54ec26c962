#pragma once
// Binary checkpoints: everything a Simulation needs to continue bit for bit
// (format and the restart protocol: docs/checkpoints.md).
//
//   header   "CRUSHDEM" "CKPT" + u32 version + u32 zero (16 bytes)
//   body     config hash, clock, timestep, threads, the ParticleStore (all
//            arrays, forces and inverse inertial masses included, handles, id
//            map, owning clump per sphere), the ClumpStore (body arrays and
//            members; the shapes come from the config), PairContacts (slots, keys, springs, stamps), WallContacts
//            (walls with their moved points, entries, springs, forces,
//            touching flags), the triaxial cell if there is one (membrane
//            state, servo targets), then named text attachments (the run
//            driver's recorder state)
//   trailer  u64 FNV-1a hash of every byte before it
// All numbers little endian, whatever the host; doubles as IEEE-754 bit
// patterns, so the values come back exactly.
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include "crushdem/boundary/membrane.hpp"
#include "crushdem/contact/contact_store.hpp"
#include "crushdem/state/clump_store.hpp"
#include "crushdem/state/particle_store.hpp"

namespace crushdem::engine {
class Simulation;
}

namespace crushdem::io {

// 2: clumps, 3: the triaxial cell, 4: breakage (lineage arrays, fragment releases;
// the particle count may differ from the config's)
inline constexpr std::uint32_t checkpoint_version = 4;

// The triaxial cell's state that carries over from one step to the next
// beyond the walls (the platens are walls: stored with their points and
// velocities). The servo's measurements (Simulation::cell_state()) and the
// membrane loads are recomputed by every step before they are used.
struct CellCheckpoint {
  boundary::MembraneState membrane;  // nodes, velocities, stiffness memory, platens, pressure
  double axial_stress = 0;           // [Pa] the platen servo's target
};

struct Checkpoint {
  std::uint64_t config_hash = 0;  // RunConfig::physics_hash of the run that wrote it
  double time = 0;                // [s]
  std::uint64_t step = 0;
  double timestep = 0;        // [s] (checked on restart: must be the same bits)
  std::uint32_t threads = 1;  // thread count of the run that wrote it
  state::ParticleStore particles;
  state::ClumpStore clumps;     // bodies and members (shapes are the config's: not stored)
  contact::PairContacts pairs;  // scratch (per_thread, active) left empty
  contact::WallContacts walls;
  std::optional<CellCheckpoint> cell;              // set iff the simulation has a triaxial cell
  std::vector<contact::PairRelease> releases;      // fragment overlaps being released
  std::map<std::string, std::string> attachments;  // name -> text
};

// Captures the dynamic state of `sim`.
Checkpoint capture_checkpoint(const engine::Simulation& sim, std::uint64_t config_hash);

// Writes `checkpoint` atomically (throws RuntimeFault on I/O failure).
void write_checkpoint(const std::filesystem::path& path, const Checkpoint& checkpoint);

// Reads a checkpoint; a missing, truncated, corrupt or foreign file is an
// InputError naming it.
Checkpoint read_checkpoint(const std::filesystem::path& path);

// Puts the checkpoint's state into `sim` (built from the same settings): the
// clock, every particle array and the id map, the contact history, the walls
// and the cell (membrane state, servo targets), the fragment releases; then
// marks the stored forces valid and forces a neighbour rebuild at the next step
// (and a rebuild of the membrane's lookup, which set_state does). The particle
// and clump counts may differ from the simulation's (breakage adds particles;
// the config hash guards against another sample). Throws InputError if the
// wall or membrane node count differs from the simulation's, or one of the two
// has a cell and the other not. The contact law is the simulation's: a driver
// that changes it mid-run (triaxial sample preparation) sets it itself.
void restore_checkpoint(engine::Simulation& sim, Checkpoint checkpoint, const std::string& source);

// To call in the uninterrupted run right after writing a checkpoint: does to
// `sim` what restore_checkpoint does to the continuing state (a neighbour
// rebuild at the next step, the membrane's lookup rebuilt now), so that the
// run and one restarted from the checkpoint continue identically, bit for bit.
void align_with_restart(engine::Simulation& sim);

}  // namespace crushdem::io
