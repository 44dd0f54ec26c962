#include <CLI/CLI.hpp>

#include "commands.hpp"

namespace crushdem::cli {

void register_apollonian_count(CLI::App& app) {
  app.add_subcommand("apollonian-count", "(not yet implemented)");
}

}  // namespace crushdem::cli
