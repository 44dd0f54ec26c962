#include <CLI/CLI.hpp>

#include "commands.hpp"

namespace crushdem::cli {

void register_analyze(CLI::App& app) {
  app.add_subcommand("analyze", "(not yet implemented)");
}

}  // namespace crushdem::cli
