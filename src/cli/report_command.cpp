#include <CLI/CLI.hpp>

#include "commands.hpp"

namespace crushdem::cli {

void register_report(CLI::App& app) {
  app.add_subcommand("report", "(not yet implemented)");
}

}  // namespace crushdem::cli
