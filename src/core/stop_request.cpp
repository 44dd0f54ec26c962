#include "crushdem/core/stop_request.hpp"

#include <csignal>

namespace crushdem {

namespace {

volatile std::sig_atomic_t pending = 0;

extern "C" void on_stop_signal(int signal) {
  if (pending != 0) {
    // The second request: the default action now (async-signal-safe calls only).
    std::signal(signal, SIG_DFL);
    std::raise(signal);
    return;
  }
  pending = signal;
}

}  // namespace

void request_stop(int signal) { pending = signal; }

int stop_requested() { return pending; }

void clear_stop_request() { pending = 0; }

std::string signal_name(int signal) {
  switch (signal) {
    case SIGINT:
      return "SIGINT";
    case SIGTERM:
      return "SIGTERM";
    default:
      return "signal " + std::to_string(signal);
  }
}

StopHandlers::StopHandlers()
    : previous_int_(std::signal(SIGINT, on_stop_signal)),
      previous_term_(std::signal(SIGTERM, on_stop_signal)) {}

StopHandlers::~StopHandlers() {
  std::signal(SIGINT, previous_int_ == SIG_ERR ? SIG_DFL : previous_int_);
  std::signal(SIGTERM, previous_term_ == SIG_ERR ? SIG_DFL : previous_term_);
}

}  // namespace crushdem
