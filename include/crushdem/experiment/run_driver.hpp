#pragma once
// `crushdem run`: a Simulation driven from a TOML config to a run directory
// (docs/config.md for the keys, docs/checkpoints.md for restarts):
//
//   <run dir>/config.toml            copy of the config used
//            states.csv              one row per state interval (stable columns)
//            snapshots.pvd           ParaView time series of snapshots/step-*.vtu
//            checkpoints/step-*.ckpt binary checkpoints (restart bit for bit)
//            summary.json            run length, timing, per-stage profile, final state
//
// Order of work: the config, the particle file (initial overlaps checked with
// the broad phase) or the checkpoint, and the Simulation (timestep checks) are
// all read and validated before the run directory is touched, so bad input
// (InputError) leaves no files. A RuntimeFault (NaN, escaped particle) stops
// the run at the next state interval, keeps the last checkpoint and writes a
// summary.json saying so; every file is written whole (write then rename).
#include <cstdint>
#include <filesystem>
#include <optional>
#include <iosfwd>

namespace crushdem::experiment {

struct RunOptions {
  std::filesystem::path config;
  std::filesystem::path restart;  // a checkpoint to continue from; empty: a fresh run
  bool resume = false;            // continue from the newest checkpoint of the run directory
  std::filesystem::path output;   // overrides [output] directory; empty: the config's
  bool force = false;             // replace the outputs of a previous run in the directory
  std::optional<int> threads;     // overrides simulation.threads (1..256); unset: the config's
  std::ostream* log = nullptr;    // progress lines and the final profile; nullptr: silent
};

struct RunResult {
  std::filesystem::path directory;
  std::uint64_t steps = 0;       // step count at the end
  double time = 0;               // [s] simulated time at the end
  std::uint64_t state_hash = 0;  // experiment::state_hash of the final particles
};

RunResult run(const RunOptions& options);

// The newest checkpoint (highest step) in `run_directory`/checkpoints, or an
// empty path if there is none.
std::filesystem::path latest_checkpoint(const std::filesystem::path& run_directory);

}  // namespace crushdem::experiment
