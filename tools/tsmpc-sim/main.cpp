// tsmpc-sim: runs a scenario with the in-process TSMPC closed loop and writes one CSV row per
// sample. The reference run the distributed system is checked against. Exits bad_input when the
// configuration or the tuning file cannot be loaded, failure when the run or the output fails.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

#include "proc/cli.hpp"
#include "control/closed_loop.hpp"
#include "proc/exit_code.hpp"
#include "proc/files.hpp"

int main(int argc, char** argv) {
  CLI::App app{"tsmpc-sim: in-process Takagi-Sugeno MPC closed loop of the system file's model (default: the quad-tilt-wing's attitude)"};
  std::string config_path, out_path, tuning_path;
  int steps = -1;
  bool quiet = false, allow_foreign = false;
  app.add_option("--config", config_path, "system configuration (YAML)")->required();
  app.add_option("--out", out_path, "CSV output, one row per sample")->required();
  app.add_option("--tuning", tuning_path, "tuning file (overrides the configuration's tuning)");
  app.add_option("--steps", steps, "number of samples (overrides scenario.steps)")->check(tsmpc::cli::at_least(1));
  app.add_flag("--allow-foreign-tuning", allow_foreign, "use a tuning file derived for another configuration (its inputs: Ts, model, parameters)");
  app.add_flag("-q,--quiet", quiet, "no summary on stdout");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return tsmpc::cli_exit(app.exit(e));
  }

  using namespace tsmpc::control;
  using tsmpc::ExitCode;
  SystemConfig cfg;
  try {
    cfg = load_system_config(config_path);
    if (!tuning_path.empty()) cfg.tuning = load_tuning_file(tuning_path, cfg, allow_foreign);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-sim: error: %s\n", e.what());
    return to_int(ExitCode::bad_input);
  }
  try {
    ClosedLoopOptions opt;
    opt.steps = steps;
    const auto t0 = std::chrono::steady_clock::now();
    const ClosedLoopResult res = run_closed_loop(cfg, cfg.tuning, opt);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    std::ostringstream csv;
    write_csv(csv, res, *cfg.model);
    tsmpc::proc::write_file_replacing(out_path, csv.str());

    if (!quiet) {
      const auto& last = res.steps.back();
      std::printf("tsmpc-sim: %zu samples of '%s' (tuning: %s) in %.3f s -> %s\n", res.steps.size(),
                  cfg.scenario.name.c_str(), cfg.tuning.method.c_str(), wall, out_path.c_str());
      const Eigen::VectorXd err = last.y_des - cfg.model->C() * res.final_state;
      std::printf("  final tracking error");
      for (int i = 0; i < cfg.model->ny(); ++i) {
        const auto& y = cfg.model->outputs()[static_cast<std::size_t>(i)];
        std::printf("  %s %.3e%s%s", y.name.c_str(), err[i], y.unit.empty() ? "" : " ", y.unit.c_str());
      }
      std::printf("\n");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tsmpc-sim: error: %s\n", e.what());
    return to_int(ExitCode::failure);
  }
  return to_int(ExitCode::ok);
}
