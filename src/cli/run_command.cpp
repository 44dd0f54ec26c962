// `crushdem run CONFIG.toml`: run a DEM simulation from a TOML config into a
// run directory (states.csv, VTU/PVD snapshots, checkpoints, summary.json);
// `--restart CHECKPOINT` or `--resume` continues it bit for bit. The driver is
// crushdem::experiment::run (src/experiment/run_driver.cpp); this file only
// maps options onto it.
#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include "commands.hpp"
#include "crushdem/experiment/run_driver.hpp"

namespace crushdem::cli {

void register_run(CLI::App& app) {
  auto options = std::make_shared<experiment::RunOptions>();
  auto quiet = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand(
      "run",
      "Run a DEM simulation of spheres or clumps described by a TOML config (every key: "
      "docs/config.md).\n"
      "Writes into the run directory ([output] directory, default runs/<config name>/ beside\n"
      "the config): config.toml (copy), states.csv (one row per state_interval: step, time,\n"
      "kinetic_energy, contacts, wall_contacts, max_overlap_rel, unbalanced_force_ratio and\n"
      "<wall>_fx,_fy,_fz), snapshots.pvd + snapshots/*.vtu (open the .pvd in ParaView),\n"
      "checkpoints/step-*.ckpt and summary.json. The config, the particle file and the\n"
      "timestep are checked before anything is written (exit code 2 on bad input); a NaN or\n"
      "an escaped particle stops the run with exit code 1, keeping the last checkpoint.\n"
      "Continue a stopped run with --resume (newest checkpoint) or --restart FILE; the\n"
      "continuation is bit-identical to an uninterrupted run with the same thread count\n"
      "(docs/checkpoints.md). With a [cell] table the config is a triaxial experiment\n"
      "(docs/triaxial.md): sample preparation and isotropic stress stages, one states.csv row\n"
      "and one snapshot per stage, and report.md with the e-log p curve at the end; SIGINT or\n"
      "SIGTERM stops it at its next equilibrium check with a checkpoint (exit 128 + signal).\n"
      "Examples: crushdem run examples/settle-bed.toml; crushdem run examples/iso-spheres.toml");
  cmd->add_option("CONFIG", options->config, "TOML config file")->required();
  auto* restart = cmd->add_option("--restart", options->restart,
                                  "Continue from this checkpoint file (checkpoints/step-*.ckpt)");
  cmd->add_flag("--resume", options->resume,
                "Continue from the newest checkpoint in the run directory")
      ->excludes(restart);
  cmd->add_option("--output", options->output,
                  "Run directory (overrides [output] directory of the config)");
  cmd->add_flag("--force", options->force,
                "Replace the outputs of a previous run in the run directory");
  cmd->add_option("--threads", options->threads,
                  "OpenMP threads, 1 to 256: overrides simulation.threads of the config (not part\n"
                  "of the physics hash: a run may be resumed on another count)");
  cmd->add_flag("--quiet", *quiet, "No progress lines on stdout");
  cmd->callback([options, quiet] {
    experiment::RunOptions o = *options;
    o.log = *quiet ? nullptr : &std::cout;
    const experiment::RunResult result = experiment::run(o);
    // A triaxial run ends with its report (e-log p, stresses, the sample before and after).
    if (std::filesystem::exists(result.directory / "membrane.pvd")) {
      report_after_run(result.directory.string());
    }
  });
}

}  // namespace crushdem::cli
