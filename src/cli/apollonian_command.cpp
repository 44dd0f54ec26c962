#include <CLI/CLI.hpp>

#include "commands.hpp"

namespace crushdem::cli {

void register_apollonian(CLI::App& app) {
  app.add_subcommand("apollonian", "(not yet implemented)");
}

}  // namespace crushdem::cli
