#pragma once
// What the two reports of tsmpc-reproduce share (reproduce.hpp): the three experiments with their
// tunings and analysed runs, and the pieces of Markdown both print. reproduce.cpp writes the
// paper's report (the quad-tilt-wing, docs/reproduction.md), study.cpp the report of any other
// model.
#include <array>
#include <filesystem>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "analysis/analysis.hpp"
#include "control/config.hpp"
#include "reproduce.hpp"
#include "robustness.hpp"
#include "tuning/analytical.hpp"
#include "tuning/certify.hpp"
#include "tuning/pso.hpp"

namespace tsmpc::reproduce::pipeline {

/// A step failed: exit code failure.
struct Failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The analytical lambda rule at fixed horizons (reproduce.cpp, analytical_lambda_at).
struct FixedHorizonResult {
  control::TuningSet tuning;
  std::vector<double> rho;  ///< per region
  double wall_time_s = 0;
};

/// The runs of a report: PSO, the analytical lambda at PSO's horizons, the analytical tuner's own.
inline constexpr std::size_t kRuns = 3;
/// Processes of a run besides the V workers: recorder, estimator, blender, plant (deploy/compose.yaml).
inline constexpr int kServicesBesideWorkers = 4;

struct Experiment {
  std::string key;    ///< file names: tuning-<key>.yaml, run-<key>.db, launch-<key>.log
  std::string label;  ///< tables and plots
  control::TuningSet tuning;
  std::filesystem::path tuning_file, system_file, db, log;
  std::string run_id;
  double run_wall_s = 0;
  analysis::RunReport report;
  tuning::CostBreakdown cost;  ///< PSO's closed-loop cost of this tuning, in-process
  tuning::CertifyResult certificate;  ///< blended-loop certificate of the tuning
};

struct Inputs {
  const Options* o;
  const control::SystemConfig* cfg;
  const tuning::AnalyticalResult* ana;
  const FixedHorizonResult* fixed;
  const tuning::PsoResult* pso;
  std::array<Experiment, kRuns>* exps;  // 0 PSO, 1 analytical lambda at PSO's horizons, 2 analytical own
  std::vector<std::filesystem::path> figures;  // outputs, commands
  double ana_wall_s = 0, fixed_wall_s = 0, pso_wall_s = 0;
  const RobustnessSection* robustness = nullptr;  // null: skipped (--robustness-samples 0)
};

/// The relative link from a report in `from_dir` to `target` (absolute when there is none).
std::string link(const std::filesystem::path& target, const std::filesystem::path& from_dir);
/// "Nc 5, Np 29" when every region has them, else "OA1 2/30; OA2 ...".
std::string horizons_of(const control::TuningSet& t);
/// horizons_of when every region has the same, else their ranges: "Nc 8-9, Np 9-54".
std::string horizon_ranges(const control::TuningSet& t);
/// The lambda of one move, one value per input: "0.1, 2.5".
std::string lambda_of_move(const Eigen::VectorXd& lambda, int inputs, int move);
/// The blended-loop certificate in one cell.
std::string certificate_cell(const tuning::CertifyResult& c);
/// The Nc, Np of PSO and of the analytical lambda at fixed horizons: "(5, 29)".
std::string fixed_horizons(const Inputs& in);
/// Numbers separated by ", ".
std::string join_values(const Eigen::VectorXd& v);
/// One row per run of the closed-loop cost table: | label | J | ITAE per output | CSE sum | QP
/// failures | SDI |.
void write_cost_rows(std::ostream& md, const Inputs& in);
/// The robustness section under `heading`, or that it was skipped (then `skipped_note` follows).
void write_robustness(std::ostream& md, const Inputs& in, const std::string& heading, const std::string& skipped_note);
/// The report's last section (kVolatileHeading): tuning wall times, run ids, files, loop health.
void write_volatile(std::ostream& md, const Inputs& in, const std::filesystem::path& doc_dir);
/// Writes the report to o.out_doc (replacing it whole).
void write_doc(const Options& o, const std::string& text);

/// The study report of a model other than the paper's (study.cpp).
void write_study_report(const Inputs& in);

}  // namespace tsmpc::reproduce::pipeline
