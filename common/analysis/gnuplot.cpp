#include "analysis/gnuplot.hpp"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "proc/process.hpp"

namespace tsmpc::analysis {

namespace fs = std::filesystem;

namespace {

// Exit code of `program script` (no shell, output into `log`), or -1 if it cannot be started.
int spawn_wait(const std::string& program, const fs::path& script, const fs::path& log) {
  proc::Options o;
  o.argv = {program, script.string()};
  o.search_path = true;
  o.out = proc::Stream::file(log);
  o.err = proc::Stream::to_stdout();
  try {
    return proc::run(o).exit.code();
  } catch (const proc::SpawnError&) {
    return -1;
  }
}

std::string read_all(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

fs::path make_private_dir() {
  static std::atomic<unsigned> counter{0};
  for (int attempt = 0; attempt < 100; ++attempt) {
    const fs::path p =
        fs::temp_directory_path() / ("tsmpc-plot-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    if (fs::create_directory(p)) return p;
  }
  throw std::runtime_error("cannot create a temporary directory for gnuplot");
}

[[noreturn]] void cannot_run(const std::string& program) {
  throw std::runtime_error("cannot run '" + program + "' (is gnuplot installed and in PATH?)");
}

}  // namespace

std::string gp_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("''") : std::string(1, c);
  return o + "'";
}

std::string gp_num(double v) {
  if (!std::isfinite(v)) return "NaN";
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

Gnuplot::Gnuplot(std::string program, int width, int height)
    : program_(std::move(program)), width_(width), height_(height), dir_(make_private_dir()) {
  static std::mutex mu;
  static std::map<std::string, std::string> cache;  // program -> terminal
  std::lock_guard lock(mu);
  if (auto it = cache.find(program_); it != cache.end()) {
    terminal_ = it->second;
    return;
  }
  const fs::path script = dir_ / "probe.gp";
  std::ofstream(script) << "set terminal pngcairo\n";
  const int rc = spawn_wait(program_, script, dir_ / "probe.log");
  if (rc < 0) {
    std::error_code ec;
    fs::remove_all(dir_, ec);
    cannot_run(program_);
  }
  terminal_ = cache[program_] = rc == 0 ? "pngcairo" : "png";
}

Gnuplot::~Gnuplot() {
  std::error_code ec;
  fs::remove_all(dir_, ec);
}

void Gnuplot::run(const fs::path& png, const std::string& body, const std::string& name, const std::string& preamble) {
  const fs::path script = dir_ / (name + ".gp");
  {
    std::ofstream f(script);
    f << "set terminal " << terminal_ << " size " << width_ << "," << height_
      << (terminal_ == "pngcairo" ? " font 'Sans,10'" : "") << " noenhanced\n"
      << "set output " << gp_quote(fs::absolute(png).string()) << "\n"
      << preamble << body << "unset multiplot\nset output\n";
    if (!f) throw std::runtime_error(script.string() + ": cannot write");
  }
  const fs::path log = dir_ / (name + ".log");
  const int rc = spawn_wait(program_, script, log);
  if (rc < 0) cannot_run(program_);
  if (rc != 0)
    throw std::runtime_error("gnuplot failed on " + png.filename().string() + " (exit " + std::to_string(rc) +
                             "): " + read_all(log));
  if (!fs::exists(png) || fs::file_size(png) == 0)
    throw std::runtime_error("gnuplot wrote no " + png.string() + ": " + read_all(log));
}

}  // namespace tsmpc::analysis
