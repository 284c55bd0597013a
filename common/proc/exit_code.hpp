#pragma once
// The exit codes of every tsmpc service and tool: a code means the same thing in every program,
// so scripts, tests and tsmpc-launch's --exit-with can act on it (docs/operations.md "Exit codes").
// Header only, no dependency.

namespace tsmpc {

enum class ExitCode : int {
  ok = 0,               // done: the run ended, the command succeeded, --help printed, or stopped by SIGINT/SIGTERM
  failure = 1,          // an error stopped the work (an exception, DDS or DDS Security refusing an entity), a check
                        // that does not hold, a command that did not take effect, a launched service that failed
  bad_input = 2,        // the command line, a configuration or an input file is wrong or refused (parse error,
                        // out-of-range value, missing or malformed file): nothing was started or written
  startup_timeout = 3,  // the peers did not match within --startup-timeout
  run_fault = 4,        // the run started and faulted: a peer stopped answering (the plant: no command within
                        // --step-timeout); what was recorded up to the fault is kept
  no_data = 5,          // the input is readable but holds nothing to work on (no runs, an unknown run, no samples)
  output_failed = 6,    // the work was done but an output could not be written (a file, a plot)
  interrupted = 130,    // stopped by SIGINT/SIGTERM before the work was complete (128 + SIGINT; resumable)
};

constexpr int to_int(ExitCode c) { return static_cast<int>(c); }

// What to exit with after CLI::App::exit(e) printed the help or the parse error: CLI11's own
// codes (105 validation, 106 required, ...) all become bad_input.
constexpr int cli_exit(int cli11_code) {
  return to_int(cli11_code == 0 ? ExitCode::ok : ExitCode::bad_input);
}

}  // namespace tsmpc
