#pragma once
// The one gnuplot driver of the project's plots (run reports, comparisons, campaign reports): a
// private temporary directory for data files and scripts, `gnuplot script` run without a shell,
// its exit status and output file checked. pngcairo when the program has it, else png.
#include <filesystem>
#include <string>

namespace tsmpc::analysis {

/// A single-quoted gnuplot string ('' is a literal quote).
std::string gp_quote(const std::string& s);
/// %.17g, or NaN (gnuplot's missing value here) for a non-finite value.
std::string gp_num(double v);

class Gnuplot {
 public:
  /// Probes the terminal once per program (cached). Throws std::runtime_error when `program`
  /// cannot be started.
  Gnuplot(std::string program, int width, int height);
  ~Gnuplot();
  Gnuplot(const Gnuplot&) = delete;
  Gnuplot& operator=(const Gnuplot&) = delete;

  /// Where data files go (removed with this object).
  const std::filesystem::path& dir() const { return dir_; }
  /// Writes `name`.gp = terminal, output `png`, `preamble`, `body`, and runs it. Throws
  /// std::runtime_error with gnuplot's output when it fails or writes no PNG.
  void run(const std::filesystem::path& png, const std::string& body, const std::string& name,
           const std::string& preamble = "set datafile missing 'NaN'\nset grid\n");

 private:
  std::string program_;
  int width_, height_;
  std::string terminal_;
  std::filesystem::path dir_;
};

}  // namespace tsmpc::analysis
