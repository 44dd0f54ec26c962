#pragma once
// A clean stop on request (SIGINT from Ctrl-C, SIGTERM from a scheduler or a
// session's end): the signal handler only records the request; the triaxial
// driver looks at it at each equilibrium check, a consistent restart point,
// writes a checkpoint there and throws StopRequested (crushdem exits with
// 128 + the signal, the shell's convention; `--resume` continues the run bit
// for bit). A second signal before that check ends the process at once (the
// default action: checkpoints are written whole or not at all).
#include <stdexcept>
#include <string>

namespace crushdem {

class StopRequested : public std::runtime_error {
 public:
  StopRequested(int signal, const std::string& message)
      : std::runtime_error(message), signal_(signal) {}
  [[nodiscard]] int signal() const { return signal_; }

 private:
  int signal_;
};

// Records a stop request (what the handler does; tests call it directly).
void request_stop(int signal);
// The signal of the pending request, 0 if none.
[[nodiscard]] int stop_requested();
void clear_stop_request();
// "SIGINT", "SIGTERM" or "signal N".
[[nodiscard]] std::string signal_name(int signal);

// Installs the handler for SIGINT and SIGTERM while it lives and puts the
// previous handlers back after (so only the runs that look at the request
// catch the signals).
class StopHandlers {
 public:
  StopHandlers();
  ~StopHandlers();
  StopHandlers(const StopHandlers&) = delete;
  StopHandlers& operator=(const StopHandlers&) = delete;

 private:
  void (*previous_int_)(int);
  void (*previous_term_)(int);
};

}  // namespace crushdem
