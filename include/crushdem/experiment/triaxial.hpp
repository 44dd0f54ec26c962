#pragma once
// The triaxial-cell experiment of `crushdem run` when the config has a [cell]
// table (docs/triaxial.md): sample preparation and isotropic compression
// through stress stages, each held to equilibrium, one state per stage.
//
//   <run dir>/config.toml                 copy of the config used
//            states.csv                   one row per equilibrated stage (stable columns:
//                                         docs/triaxial.md); stage 0 = the prepared sample
//            snapshots/stage-NNN.vtu      the particles at each stage (ParaView)
//            snapshots/membrane-stage-NNN.vtu  the membrane at each stage (triangles)
//            snapshots.pvd, membrane.pvd  time series of both
//            summary.json                 initial voids ratio, stages, timing, profile
//            checkpoints/stage-NNN.ckpt   at the end of every stage; with
//                                         output.checkpoint_interval also
//                                         stage-NNN-step-S.ckpt within a stage
//
// RunOptions::restart / resume continue from a checkpoint, bit for bit the
// uninterrupted run with the same thread count (docs/checkpoints.md, "Triaxial
// runs"); the physics hash must match (only threads and [output] may change).
//
// Sample preparation: particles placed at random (positions and orientations,
// no overlap) in the cell's cylinder, then the cell closes on them with the
// friction lowered to [sample] preparation_friction until the first stress
// stage is in equilibrium; friction is then restored and the sample
// re-equilibrated: that is stage 0 and its voids ratio the initial one.
#include <cstdint>
#include <filesystem>
#include <iosfwd>

#include "crushdem/engine/simulation.hpp"
#include "crushdem/experiment/run_driver.hpp"
#include "crushdem/io/run_config.hpp"

namespace crushdem::experiment {

struct TriaxialResult {
  std::filesystem::path directory;
  std::size_t stages = 0;        // states recorded (stage 0 included)
  double initial_voids_ratio = 0;
  double final_voids_ratio = 0;
  std::uint64_t steps = 0;
  std::uint64_t state_hash = 0;  // of the final particles
};

// The membrane's slow pressure correction (docs/triaxial.md, "A stage"): the
// confining pressure [Pa] after one check, from the measured radial stress
// (`measured`), the stage's radial target and the pressure now. It moves the
// pressure against the relative error by a fifth of it, at most 2 % a check,
// within [0.8, 1.25] x target, and leaves it when the error is within half of
// `servo_error` or when the error is 10 % or more (a transient the membrane's
// own servo has not caught up with) -- unless then the sample is in balance
// with the membrane (measured within 5 % of the pressure): the pressure itself
// is off, walked to a bound during a transient, and only the correction can
// bring it back (without this escape a clump B run latched at 0.8 x target).
double corrected_membrane_pressure(double measured, double target, double pressure,
                                   double servo_error);

// The Verlet skin of a crushing run in the cell when the config leaves
// simulation.neighbour_skin at 0 (automatic) [m]: a twentieth of the sample's
// smallest equivalent diameter times the smallest member (sub-sphere) diameter
// over its shape's equivalent diameter (1 for spheres; 0.382 for the D cycle,
// D2's members). Fixed for the run, so a restart from fragments gets the same.
// `config` must hold triaxial settings.
double crushing_skin(const io::RunConfig& config);

// The membrane's hold depth [m] of a [cell] config (docs/membrane.md,
// "Holding fines"): cell.membrane_hold_depth if given; else under
// contact.stiffness_scaling = "ball_series" a quarter of the facet width
// 2 pi R / n_around, and 0 under the deformability scaling.
[[nodiscard]] double membrane_hold_depth(const io::RunConfig& config);

// The simulation of a triaxial run at one of its checkpoints, exactly as a
// restart restores it (crushdem bench-checkpoint times the engine on it). An
// InputError if the checkpoint is another run's (physics hash, timestep).
// `config` must hold triaxial settings.
engine::Simulation restore_triaxial_checkpoint(const io::RunConfig& config,
                                               const std::filesystem::path& checkpoint);

// `config` must hold triaxial settings (read_run_config of a [cell] config).
TriaxialResult run_triaxial(const RunOptions& options, const io::RunConfig& config);

}  // namespace crushdem::experiment
